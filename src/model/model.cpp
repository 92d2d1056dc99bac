#include "sculptor/model/model.hpp"

#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor {

int SculptorModel::find_part(const std::string& part_name) const {
  for (std::size_t i = 0; i < parts.size(); ++i)
    if (parts[i].name == part_name) return static_cast<int>(i);
  return -1;
}

const LandmarkGroup* SculptorModel::find_landmarks(const std::string& group_name) const {
  for (const LandmarkGroup& g : landmarks)
    if (g.name == group_name) return &g;
  return nullptr;
}

std::size_t SculptorModel::array_bytes() const {
  std::size_t bytes = sizeof(float) * (v_template.size() + shapedirs.size() + traitdirs.size() +
                                       exprdirs.size() + posedirs.size() + lbs_weights.size() +
                                       uv.size() + tex_mean.size() + tex_basis.size());
  bytes += (sizeof(float) + sizeof(int)) * joint_regressor.nonZeros();
  for (const ModelPart& p : parts) bytes += sizeof(int) * p.faces.size();
  for (const LandmarkGroup& g : landmarks)
    bytes += sizeof(int) * g.vertices.size() + sizeof(float) * g.weights.size();
  return bytes;
}

namespace {

void check_basis(const BasisMatrix& basis, Eigen::Index rows, const std::string& context,
                 const char* field) {
  if (basis.cols() == 0 && basis.rows() == 0) return;
  SCULPTOR_CHECK(basis.rows() == rows, FormatError,
                 "{}: '{}' has {} rows, expected {} (3 x vertices)", context, field, basis.rows(),
                 rows);
  SCULPTOR_CHECK(basis.allFinite(), FormatError, "{}: '{}' contains NaN or Inf", context, field);
}

}  // namespace

void validate_model(const SculptorModel& m, const std::string& context) {
  const Eigen::Index V = m.v_template.rows();
  SCULPTOR_CHECK(V > 0, FormatError, "{}: 'v_template' is empty", context);
  SCULPTOR_CHECK(m.v_template.allFinite(), FormatError, "{}: 'v_template' contains NaN or Inf",
                 context);
  SCULPTOR_CHECK(!m.parts.empty(), FormatError, "{}: the model has no parts", context);
  int next = 0;
  for (const ModelPart& p : m.parts) {
    SCULPTOR_CHECK(p.first_vertex == next && p.num_vertices >= 0, FormatError,
                   "{}: part '{}' starts at vertex {} with {} vertices, expected it to start at {}",
                   context, p.name, p.first_vertex, p.num_vertices, next);
    next += p.num_vertices;
    if (p.faces.size() > 0) {
      SCULPTOR_CHECK(p.faces.minCoeff() >= 0 && p.faces.maxCoeff() < p.num_vertices, FormatError,
                     "{}: 'faces_{}' indexes vertices {}..{}, expected 0..{}", context, p.name,
                     p.faces.minCoeff(), p.faces.maxCoeff(), p.num_vertices - 1);
    }
  }
  SCULPTOR_CHECK(next == V, FormatError, "{}: parts cover {} vertices, 'v_template' has {}",
                 context, next, V);
  check_basis(m.shapedirs, 3 * V, context, "shapedirs");
  check_basis(m.traitdirs, 3 * V, context, "traitdirs");
  check_basis(m.posedirs, 3 * V, context, "posedirs");
  SCULPTOR_CHECK(m.posedirs.size() == 0 || m.posedirs.cols() == kNumPoseFeatures, FormatError,
                 "{}: 'posedirs' has {} columns, expected {}", context, m.posedirs.cols(),
                 kNumPoseFeatures);
  if (m.exprdirs.size() > 0) {
    const int face = m.find_part("face");
    SCULPTOR_CHECK(face >= 0, FormatError, "{}: 'exprdirs' given but the model has no 'face' part",
                   context);
    check_basis(m.exprdirs, 3 * m.parts[face].num_vertices, context, "exprdirs");
  }
  SCULPTOR_CHECK(m.lbs_weights.rows() == V, FormatError,
                 "{}: 'lbs_weights' has {} rows, expected {} (vertices)", context,
                 m.lbs_weights.rows(), V);
  SCULPTOR_CHECK(m.lbs_weights.allFinite(), FormatError, "{}: 'lbs_weights' contains NaN or Inf",
                 context);
  SCULPTOR_CHECK(m.joint_regressor.rows() == kNumJoints && m.joint_regressor.cols() == V,
                 FormatError, "{}: joint regressor is {}x{}, expected {}x{}", context,
                 m.joint_regressor.rows(), m.joint_regressor.cols(), kNumJoints, V);
  for (const LandmarkGroup& g : m.landmarks) {
    const auto n = static_cast<Eigen::Index>(g.names.size());
    SCULPTOR_CHECK(g.vertices.rows() == n && g.weights.rows() == n, FormatError,
                   "{}: landmark group '{}' has {} names, {} vertex rows and {} weight rows",
                   context, g.name, n, g.vertices.rows(), g.weights.rows());
    if (n > 0) {
      SCULPTOR_CHECK(g.vertices.minCoeff() >= 0 && g.vertices.maxCoeff() < V, FormatError,
                     "{}: landmark group '{}' indexes vertex {}..{}, expected 0..{}", context,
                     g.name, g.vertices.minCoeff(), g.vertices.maxCoeff(), V - 1);
      SCULPTOR_CHECK(g.weights.allFinite(), FormatError,
                     "{}: landmark group '{}' has non-finite weights", context, g.name);
    }
  }
  if (m.uv.size() > 0) {
    const int face = m.find_part("face");
    SCULPTOR_CHECK(face >= 0, FormatError, "{}: 'uv' is present but the model has no face part",
                   context);
    const int nf = m.parts[static_cast<std::size_t>(face)].num_vertices;
    SCULPTOR_CHECK(m.uv.rows() == nf, FormatError,
                   "{}: 'uv' has {} rows, expected {} (one per face vertex)", context, m.uv.rows(),
                   nf);
    SCULPTOR_CHECK(m.uv.allFinite(), FormatError, "{}: 'uv' contains NaN or Inf", context);
  }
  SCULPTOR_CHECK(m.tex_basis.size() == 0 || m.tex_mean.size() > 0, FormatError,
                 "{}: 'tex_basis' is present without 'tex_mean'", context);
  if (m.tex_basis.size() > 0 || m.tex_mean.size() > 0) {
    SCULPTOR_CHECK(m.uv.size() > 0, FormatError,
                   "{}: 'tex_mean' is present without 'uv' (the texture needs the face's UV "
                   "layout)",
                   context);
    SCULPTOR_CHECK(m.tex_mean.allFinite() && m.tex_basis.allFinite(), FormatError,
                   "{}: 'tex_mean' or 'tex_basis' contains NaN or Inf", context);
    const Eigen::Index texels = Eigen::Index{3} * m.tex_width * m.tex_height;
    SCULPTOR_CHECK(m.tex_mean.size() == texels, FormatError,
                   "{}: 'tex_mean' has {} values, expected {} ({}x{}x3)", context,
                   m.tex_mean.size(), texels, m.tex_width, m.tex_height);
    SCULPTOR_CHECK(m.tex_basis.size() == 0 || m.tex_basis.rows() == texels, FormatError,
                   "{}: 'tex_basis' has {} rows, expected {}", context, m.tex_basis.rows(), texels);
  }
  SCULPTOR_CHECK(m.expression_names.empty() ||
                     static_cast<int>(m.expression_names.size()) == m.num_expression(),
                 FormatError, "{}: meta.expression_names has {} names, expected {} (n_expression)",
                 context, m.expression_names.size(), m.num_expression());
}

Eigen::SparseMatrix<float, Eigen::RowMajor> condyle_midpoint_regressor(
    int num_vertices, const std::vector<int>& condyle_left, const std::vector<int>& condyle_right) {
  SCULPTOR_CHECK(
      !condyle_left.empty() && !condyle_right.empty(), InvalidArgument,
      "condyle vertex sets: left has {}, right has {} vertices, expected at least one each",
      condyle_left.size(), condyle_right.size());
  std::vector<Eigen::Triplet<float>> triplets;
  for (int joint = 0; joint < kNumJoints; ++joint) {
    for (const auto* set : {&condyle_left, &condyle_right}) {
      const float w = 0.5f / static_cast<float>(set->size());
      for (int v : *set) {
        SCULPTOR_CHECK(v >= 0 && v < num_vertices, InvalidArgument,
                       "condyle vertex {} is out of range 0..{}", v, num_vertices - 1);
        triplets.emplace_back(joint, v, w);
      }
    }
  }
  Eigen::SparseMatrix<float, Eigen::RowMajor> J(kNumJoints, num_vertices);
  J.setFromTriplets(triplets.begin(), triplets.end());
  return J;
}

}  // namespace sculptor
