#include "corner_normals.hpp"

#include <cmath>
#include <numbers>
#include <vector>

namespace sculptor::detail {

Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> corner_normals(const TriMesh& mesh,
                                                                         double crease_angle_deg) {
  const Eigen::Index nf = mesh.F.rows(), nv = mesh.V.rows();
  // Area-weighted face normals (twice the area) and their unit directions.
  Eigen::MatrixX3d area_normal(nf, 3), unit(nf, 3);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0));
    const Eigen::RowVector3d n = (mesh.V.row(mesh.F(f, 1)) - a).cross(mesh.V.row(mesh.F(f, 2)) - a);
    area_normal.row(f) = n;
    const double len = n.norm();
    unit.row(f) = len > 0 ? Eigen::RowVector3d(n / len) : Eigen::RowVector3d::Zero();
  }
  Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> out(nf, 9);
  const bool smooth = crease_angle_deg >= 180.0;
  if (smooth) {
    Eigen::MatrixX3d vertex = Eigen::MatrixX3d::Zero(nv, 3);
    for (Eigen::Index f = 0; f < nf; ++f) {
      for (int k = 0; k < 3; ++k) vertex.row(mesh.F(f, k)) += area_normal.row(f);
    }
    for (Eigen::Index f = 0; f < nf; ++f) {
      for (int k = 0; k < 3; ++k) {
        const Eigen::RowVector3d n = vertex.row(mesh.F(f, k));
        const double len = n.norm();
        out.block<1, 3>(f, 3 * k) = len > 0 ? Eigen::RowVector3d(n / len) : n;
      }
    }
    return out;
  }
  // Faces around each vertex, in CSR form (in face order, so sums are deterministic).
  std::vector<int> start(nv + 1, 0), faces(std::size_t(nf) * 3);
  for (Eigen::Index f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) ++start[mesh.F(f, k) + 1];
  }
  for (Eigen::Index v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (Eigen::Index f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) faces[fill[mesh.F(f, k)]++] = static_cast<int>(f);
  }
  const double cos_crease = std::cos(crease_angle_deg * std::numbers::pi / 180.0);
  for (Eigen::Index f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.F(f, k);
      Eigen::RowVector3d n = Eigen::RowVector3d::Zero();
      for (int j = start[v]; j < start[v + 1]; ++j) {
        const int g = faces[j];
        if (g == f || unit.row(g).dot(unit.row(f)) >= cos_crease) n += area_normal.row(g);
      }
      const double len = n.norm();
      out.block<1, 3>(f, 3 * k) = len > 0 ? Eigen::RowVector3d(n / len) : n;
    }
  }
  return out;
}

}  // namespace sculptor::detail
