#include "io/mesh_checks.hpp"

#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor::io::detail {
namespace {

template <typename Matrix>
void check_finite(const Matrix& m, const char* field, const std::filesystem::path& path) {
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      SCULPTOR_CHECK(std::isfinite(m(i, j)), InvalidArgument,
                     "{}: cannot write: {} row {} column {} is {}, expected a finite number",
                     path.string(), field, i, j, m(i, j));
    }
  }
}

void check_indices(const Eigen::MatrixX3i& idx, Eigen::Index bound, const char* field,
                   const char* target, const std::filesystem::path& path) {
  for (Eigen::Index i = 0; i < idx.rows(); ++i) {
    for (int j = 0; j < 3; ++j) {
      SCULPTOR_CHECK(idx(i, j) >= 0 && idx(i, j) < bound, InvalidArgument,
                     "{}: cannot write: {} row {} holds index {}, expected 0..{} (rows of {})",
                     path.string(), field, i, idx(i, j), bound - 1, target);
    }
  }
}

// An attribute with corner indices (UV/F_uv, N/F_n) or one row per vertex.
void check_attribute(const TriMesh& mesh, Eigen::Index attr_rows, const Eigen::MatrixX3i& corners,
                     const char* attr, const char* corner_field,
                     const std::filesystem::path& path) {
  if (corners.rows() > 0) {
    SCULPTOR_CHECK(corners.rows() == mesh.F.rows(), InvalidArgument,
                   "{}: cannot write: {} has {} rows, expected {} (rows of F)", path.string(),
                   corner_field, corners.rows(), mesh.F.rows());
    check_indices(corners, attr_rows, corner_field, attr, path);
  } else if (attr_rows > 0) {
    SCULPTOR_CHECK(attr_rows == mesh.V.rows(), InvalidArgument,
                   "{}: cannot write: {} has {} rows and {} is empty, expected one row per "
                   "vertex ({})",
                   path.string(), attr, attr_rows, corner_field, mesh.V.rows());
  }
}

}  // namespace

void check_mesh_for_write(const TriMesh& mesh, const std::filesystem::path& path) {
  check_finite(mesh.V, "V", path);
  check_indices(mesh.F, mesh.V.rows(), "F", "V", path);
  check_finite(mesh.UV, "UV", path);
  check_attribute(mesh, mesh.UV.rows(), mesh.F_uv, "UV", "F_uv", path);
  check_finite(mesh.N, "N", path);
  check_attribute(mesh, mesh.N.rows(), mesh.F_n, "N", "F_n", path);
  SCULPTOR_CHECK(mesh.colors.rows() == 0 || mesh.colors.rows() == mesh.V.rows(), InvalidArgument,
                 "{}: cannot write: colors has {} rows, expected {} (one per vertex)",
                 path.string(), mesh.colors.rows(), mesh.V.rows());
  for (const auto& [name, values] : mesh.vertex_scalars) {
    SCULPTOR_CHECK(values.size() == mesh.V.rows(), InvalidArgument,
                   "{}: cannot write: vertex scalar '{}' has {} values, expected {} (one per "
                   "vertex)",
                   path.string(), name, values.size(), mesh.V.rows());
    for (Eigen::Index i = 0; i < values.size(); ++i) {
      SCULPTOR_CHECK(std::isfinite(values[i]), InvalidArgument,
                     "{}: cannot write: vertex scalar '{}' at vertex {} is {}, expected a finite "
                     "number",
                     path.string(), name, i, values[i]);
    }
  }
  int next_free = 0;
  for (const FaceGroup& g : mesh.groups) {
    SCULPTOR_CHECK(g.first_face >= next_free && g.face_count >= 0 &&
                       static_cast<long long>(g.first_face) + g.face_count <= mesh.F.rows(),
                   InvalidArgument,
                   "{}: cannot write: group '{}' covers faces [{}, {}), expected an ordered, "
                   "non-overlapping run inside [{}, {})",
                   path.string(), g.name, g.first_face,
                   static_cast<long long>(g.first_face) + g.face_count, next_free, mesh.F.rows());
    next_free = g.first_face + g.face_count;
  }
}

bool has_per_vertex_normals(const TriMesh& mesh) {
  return mesh.N.rows() > 0 && mesh.N.rows() == mesh.V.rows() &&
         (mesh.F_n.rows() == 0 || mesh.F_n == mesh.F);
}

bool has_per_vertex_uvs(const TriMesh& mesh) {
  return mesh.UV.rows() > 0 && mesh.UV.rows() == mesh.V.rows() &&
         (mesh.F_uv.rows() == 0 || mesh.F_uv == mesh.F);
}

void append_fan(const std::vector<int>& corners, std::vector<int>& triangles) {
  for (std::size_t k = 1; k + 1 < corners.size(); ++k) {
    triangles.push_back(corners[0]);
    triangles.push_back(corners[k]);
    triangles.push_back(corners[k + 1]);
  }
}

Eigen::MatrixX3i to_faces(const std::vector<int>& triangles) {
  const auto rows = static_cast<Eigen::Index>(triangles.size() / 3);
  return Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(triangles.data(),
                                                                                  rows, 3);
}

Eigen::MatrixX3d to_rows3(const std::vector<double>& values) {
  const auto rows = static_cast<Eigen::Index>(values.size() / 3);
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(values.data(),
                                                                                     rows, 3);
}

}  // namespace sculptor::io::detail
