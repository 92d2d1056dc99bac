#include "sculptor/learning/expression_basis.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/io/npz.hpp"
#include "sculptor/registration/procrustes.hpp"

namespace sculptor::learning {
namespace {

constexpr double kCmToMm = 10.0;
constexpr int kSkinVertices = 11248;  // ICT: face 0-9408, head and neck 9409-11247 (README)

Eigen::MatrixX3d rows_of(const io::NpyArray& a, std::int64_t first, std::int64_t n, const std::string& what) {
  const std::vector<double> v = a.to_vector<double>(what);
  Eigen::MatrixX3d m(n, 3);
  for (std::int64_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) m(i, c) = kCmToMm * v[static_cast<size_t>(3 * (first + i) + c)];
  return m;
}

}  // namespace

IctFaceKit read_ict_facekit(const std::filesystem::path& dir) {
  const auto npz_path = dir / "ict_facekit_shapes.npz";
  const io::NpzArchive npz = io::read_npz(npz_path);
  auto get = [&](const char* key) -> const io::NpyArray& {
    const auto it = npz.find(key);
    if (it == npz.end()) throw FormatError(fmt::format("{}: no array '{}'", npz_path.string(), key));
    return it->second;
  };
  const io::NpyArray& neutral = get("neutral");
  const io::NpyArray& expression = get("expression");
  SCULPTOR_CHECK(neutral.shape.size() == 2 && neutral.shape[1] == 3 && neutral.shape[0] >= kSkinVertices,
                 FormatError, "{}: 'neutral' has shape [{}], expected [V >= {}, 3]", npz_path.string(),
                 fmt::join(neutral.shape, ", "), kSkinVertices);
  const std::int64_t V = neutral.shape[0];
  SCULPTOR_CHECK(expression.shape.size() == 3 && expression.shape[1] == V && expression.shape[2] == 3,
                 FormatError, "{}: 'expression' has shape [{}], expected [E, {}, 3]", npz_path.string(),
                 fmt::join(expression.shape, ", "), V);
  const io::NpyArray& identity = get("identity");
  SCULPTOR_CHECK(identity.shape.size() == 3 && identity.shape[1] == V && identity.shape[2] == 3,
                 FormatError, "{}: 'identity' has shape [{}], expected [K, {}, 3]", npz_path.string(),
                 fmt::join(identity.shape, ", "), V);
  IctFaceKit ict;
  ict.neutral = rows_of(neutral, 0, V, npz_path.string() + ": neutral");
  // Shapes minus the neutral, skin vertices only (the rest is never read).
  auto offsets_of = [&](const io::NpyArray& a, const char* what) {
    const std::vector<double> x = a.to_vector<double>(npz_path.string() + ": " + what);
    std::vector<Eigen::MatrixX3d> out;
    for (std::int64_t e = 0; e < a.shape[0]; ++e) {
      Eigen::MatrixX3d d(kSkinVertices, 3);
      for (std::int64_t i = 0; i < kSkinVertices; ++i)
        for (int c = 0; c < 3; ++c)
          d(i, c) = kCmToMm * x[static_cast<size_t>((e * V + i) * 3 + c)] - ict.neutral(i, c);
      SCULPTOR_CHECK(d.allFinite(), FormatError, "{}: {} {} is not finite", npz_path.string(), what, e);
      out.push_back(std::move(d));
    }
    return out;
  };
  ict.offsets = offsets_of(expression, "expression");
  ict.identity = offsets_of(identity, "identity");
  const auto json_path = dir / "vertex_indices.json";
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_file_bytes(json_path));
    ict.names = j.at("expressions").get<std::vector<std::string>>();
    ict.ibug68 = j.at("idx_to_landmark_verts").get<std::vector<int>>();
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: {} (expected 'expressions' and 'idx_to_landmark_verts')",
                                  json_path.string(), e.what()));
  }
  SCULPTOR_CHECK(ict.names.size() == ict.offsets.size(), FormatError,
                 "{}: {} expression names for {} expression shapes in {}", json_path.string(),
                 ict.names.size(), ict.offsets.size(), npz_path.string());
  SCULPTOR_CHECK(ict.ibug68.size() == 68, FormatError, "{}: idx_to_landmark_verts has {} ids, expected 68",
                 json_path.string(), ict.ibug68.size());
  for (int v : ict.ibug68)
    SCULPTOR_CHECK(v >= 0 && v < kSkinVertices, FormatError, "{}: landmark vertex {} is not on the skin",
                   json_path.string(), v);
  const auto obj_path = dir / "generic_neutral_mesh.obj";
  const TriMesh mesh = io::read_mesh(obj_path);
  SCULPTOR_CHECK(mesh.num_vertices() == V, FormatError, "{}: {} vertices, {} has {}", obj_path.string(),
                 mesh.num_vertices(), npz_path.string(), V);
  std::vector<Eigen::Vector3i> skin;
  for (int f = 0; f < mesh.num_faces(); ++f)
    if (mesh.F.row(f).maxCoeff() < kSkinVertices) skin.emplace_back(mesh.F.row(f).transpose());
  ict.skin_faces.resize(static_cast<Eigen::Index>(skin.size()), 3);
  for (size_t f = 0; f < skin.size(); ++f) ict.skin_faces.row(static_cast<Eigen::Index>(f)) = skin[f].transpose();
  return ict;
}

void ExpressionTransferOptions::validate() const {
  SCULPTOR_CHECK(full_weight_mm >= 0 && zero_weight_mm > full_weight_mm && smoothing_steps >= 0,
                 InvalidArgument,
                 "ExpressionTransferOptions: full_weight_mm {} and zero_weight_mm {} must satisfy "
                 "0 <= full < zero; smoothing_steps {} >= 0",
                 full_weight_mm, zero_weight_mm, smoothing_steps);
}

namespace {
ExpressionBasis transfer_offsets(const TriMesh& face, const Eigen::VectorXi& face_ibug68, const IctFaceKit& ict,
                                 const std::vector<Eigen::MatrixX3d>& offsets, std::vector<std::string> names,
                                 const ExpressionTransferOptions& o) {
  o.validate();
  SCULPTOR_CHECK(face_ibug68.size() == 68, InvalidArgument, "transfer_expressions: {} iBUG ids, expected 68",
                 face_ibug68.size());
  // ICT -> our face on the 51 inner points (17..67).
  Eigen::MatrixX3d src(51, 3), dst(51, 3);
  for (int k = 17; k < 68; ++k) {
    src.row(k - 17) = ict.neutral.row(ict.ibug68[static_cast<size_t>(k)]);
    dst.row(k - 17) = face.V.row(face_ibug68(k));
  }
  const registration::SimilarityTransform T =
      registration::procrustes(src, dst, {}, {.with_scale = true});
  ExpressionBasis b;
  b.names = std::move(names);
  b.landmark_rms_mm = std::sqrt((T.apply(src) - dst).rowwise().squaredNorm().mean());
  TriMesh skin;
  skin.V = T.apply(Eigen::MatrixX3d(ict.neutral.topRows(kSkinVertices)));
  skin.F = ict.skin_faces;
  const SurfaceIndex index(skin);
  const int V = face.num_vertices(), n = static_cast<int>(offsets.size());
  b.E.setZero(3 * V, n);
  b.weight.setZero(V);
  const Eigen::Matrix3d A = T.s * T.R;
#pragma omp parallel for schedule(static)
  for (int v = 0; v < V; ++v) {
    const SurfacePoint p = index.closest_point(face.V.row(v).transpose());
    double w = 1.0 - std::clamp((p.distance - o.full_weight_mm) / (o.zero_weight_mm - o.full_weight_mm), 0.0, 1.0);
    if (p.on_boundary) w = 0.0;
    b.weight(v) = w;
    if (w == 0.0) continue;
    for (int e = 0; e < n; ++e) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      for (int c = 0; c < 3; ++c) d += p.bary(c) * offsets[static_cast<size_t>(e)].row(skin.F(p.face, c)).transpose();
      b.E.block<3, 1>(3 * v, e) = w * (A * d);
    }
  }
  // Where the offsets fade (weight < 1), replace them by the average of the neighbours' a few
  // dozen times (Jacobi steps toward a harmonic extension from the fully weighted vertices), so
  // that the fade is smooth instead of a crease along ICT's face boundary (seen in renders of
  // jawOpen along the jaw line).
  std::vector<std::vector<int>> nb(static_cast<size_t>(V));
  for (int f = 0; f < face.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      nb[static_cast<size_t>(face.F(f, k))].push_back(face.F(f, (k + 1) % 3));
      nb[static_cast<size_t>(face.F(f, (k + 1) % 3))].push_back(face.F(f, k));
    }
  for (int it = 0; it < o.smoothing_steps; ++it) {
    const Eigen::MatrixXd prev = b.E;
#pragma omp parallel for schedule(static)
    for (int v = 0; v < V; ++v) {
      if (b.weight(v) >= 1.0 || nb[static_cast<size_t>(v)].empty()) continue;
      Eigen::MatrixXd avg = Eigen::MatrixXd::Zero(3, n);
      for (int u : nb[static_cast<size_t>(v)]) avg += prev.middleRows(3 * u, 3);
      b.E.middleRows(3 * v, 3) = avg / static_cast<double>(nb[static_cast<size_t>(v)].size());
    }
  }
  return b;
}
}  // namespace

ExpressionBasis transfer_expressions(const TriMesh& face, const Eigen::VectorXi& face_ibug68,
                                     const IctFaceKit& ict, const ExpressionTransferOptions& o) {
  return transfer_offsets(face, face_ibug68, ict, ict.offsets, ict.names, o);
}

ExpressionBasis transfer_identity(const TriMesh& face, const Eigen::VectorXi& face_ibug68,
                                  const IctFaceKit& ict, const ExpressionTransferOptions& o) {
  std::vector<std::string> names;
  for (size_t k = 0; k < ict.identity.size(); ++k) names.push_back(fmt::format("identity_{:03d}", k));
  return transfer_offsets(face, face_ibug68, ict, ict.identity, std::move(names), o);
}

}  // namespace sculptor::learning
