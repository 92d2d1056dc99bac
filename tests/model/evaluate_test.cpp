#include "sculptor/model/evaluate.hpp"

#include <gtest/gtest.h>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/model/random_model.hpp"

namespace sculptor {
namespace {

RandomModelOptions small_options() {
  RandomModelOptions o;
  o.mandible_rows = 8, o.mandible_cols = 9;
  o.maxilla_rows = 9, o.maxilla_cols = 10;
  o.face_rows = 10, o.face_cols = 11;
  o.num_shape = 6, o.num_trait = 3, o.num_expression = 4;
  o.seed = 3;
  return o;
}

// Straightforward double-precision evaluation of paper eq. (2) for one subject, written
// without blocking or batching, to check the optimised evaluator against.
Eigen::MatrixX3d naive_forward(const SculptorModel& m, const ModelParams& p) {
  const int V = m.num_vertices();
  Eigen::VectorXd T = Eigen::Map<const Eigen::VectorXf>(m.v_template.data(), 3 * V).cast<double>();
  auto pad = [](const Eigen::VectorXf& v, int n) {
    Eigen::VectorXd out = Eigen::VectorXd::Zero(n);
    out.head(v.size()) = v.cast<double>();
    return out;
  };
  T += m.shapedirs.cast<double>() * pad(p.shape, m.num_shape());
  T += m.traitdirs.cast<double>() * pad(p.trait, m.num_trait());
  Eigen::MatrixXd Jreg = Eigen::MatrixXf(m.joint_regressor).cast<double>();
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> TV(T.data(), V,
                                                                                       3);
  const Eigen::MatrixXd J = Jreg * TV;
  const ModelPart& face = m.parts[m.find_part("face")];
  if (m.num_expression() > 0)
    T.segment(3 * face.first_vertex, 3 * face.num_vertices) +=
        m.exprdirs.cast<double>() * pad(p.expression, m.num_expression());
  const Eigen::Matrix3d R0 = rodrigues(p.global_rot.cast<double>());
  const Eigen::Matrix3d R1 = rodrigues(p.jaw_rot.cast<double>());
  const Eigen::Matrix3d F = R1 - Eigen::Matrix3d::Identity();
  Eigen::VectorXd feature(9);
  for (int i = 0; i < 9; ++i) feature(i) = F(i / 3, i % 3);
  T += m.posedirs.cast<double>() * feature;
  Eigen::Matrix4d G0 = Eigen::Matrix4d::Identity(), L1 = Eigen::Matrix4d::Identity();
  G0.topLeftCorner<3, 3>() = R0;
  G0.topRightCorner<3, 1>() = J.row(0).transpose();
  L1.topLeftCorner<3, 3>() = R1;
  L1.topRightCorner<3, 1>() = (J.row(1) - J.row(0)).transpose() + p.jaw_trans.cast<double>();
  const Eigen::Matrix4d G1 = G0 * L1;
  Eigen::Matrix4d A[2] = {G0, G1};
  A[0].topRightCorner<3, 1>() -= G0.topLeftCorner<3, 3>() * J.row(0).transpose();
  A[1].topRightCorner<3, 1>() -= G1.topLeftCorner<3, 3>() * J.row(1).transpose();
  Eigen::MatrixX3d out(V, 3);
  for (int v = 0; v < V; ++v) {
    const Eigen::Vector4d x(T(3 * v), T(3 * v + 1), T(3 * v + 2), 1.0);
    const Eigen::Vector4d y = m.lbs_weights(v, 0) * (A[0] * x) + m.lbs_weights(v, 1) * (A[1] * x);
    out.row(v) = y.head<3>().transpose() + p.transl.cast<double>().transpose();
  }
  return out;
}

ModelParams random_params(const SculptorModel& m, int seed) {
  srand(seed);
  ModelParams p;
  p.shape = Eigen::VectorXf::Random(m.num_shape());
  p.trait = Eigen::VectorXf::Random(m.num_trait());
  p.expression = Eigen::VectorXf::Random(m.num_expression());
  p.global_rot = 0.3f * Eigen::Vector3f::Random();
  p.jaw_rot = 0.3f * Eigen::Vector3f::Random();
  p.jaw_trans = 2.0f * Eigen::Vector3f::Random();
  p.transl = 10.0f * Eigen::Vector3f::Random();
  return p;
}

TEST(Evaluate, ZeroParamsGiveTheTemplateExactly) {
  const SculptorModel m = make_random_model(small_options());
  const VerticesF v = evaluate(m, ModelParams{});
  EXPECT_EQ((v - m.v_template).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(Evaluate, MatchesNaiveDoublePrecisionFormula) {
  const SculptorModel m = make_random_model(small_options());
  for (int seed = 0; seed < 5; ++seed) {
    const ModelParams p = random_params(m, seed);
    const Eigen::MatrixX3d expected = naive_forward(m, p);
    const VerticesF got = evaluate(m, p);
    // float32 arithmetic on coordinates of ~100 mm: 1e-4 mm is ~50 float ulps.
    EXPECT_LT((got.cast<double>() - expected).cwiseAbs().maxCoeff(), 1e-4) << "seed " << seed;
  }
}

TEST(Evaluate, BatchEqualsSingleAndIsIndependentOfThreadCount) {
  const SculptorModel m = make_random_model(small_options());
  std::vector<ModelParams> batch;
  for (int s = 0; s < 7; ++s) batch.push_back(random_params(m, s));
  const ForwardBatch one = evaluate_batch(m, batch, {1});
  const ForwardBatch two = evaluate_batch(m, batch, {2});
  EXPECT_EQ(one.vertices, two.vertices);  // bit-identical
  EXPECT_EQ(one.joints, two.joints);
  for (int b = 0; b < 7; ++b) {
    const VerticesF single = evaluate(m, batch[b]);
    const Eigen::Map<const VerticesF> row(one.vertices.row(b).data(), m.num_vertices(), 3);
    EXPECT_LT((single - row).cwiseAbs().maxCoeff(), 1e-4f);
  }
}

TEST(Evaluate, JawRotationMovesOnlyJawWeightedVertices) {
  const SculptorModel m = make_random_model(small_options());
  ModelParams p;
  p.jaw_rot = Eigen::Vector3f(0.3f, 0.0f, 0.0f);
  const VerticesF v = evaluate(m, p);
  const ModelPart& maxilla = m.parts[m.find_part("maxilla")];
  const ModelPart& mandible = m.parts[m.find_part("mandible")];
  const auto rows = [](const VerticesF& x, const ModelPart& part) {
    return x.middleRows(part.first_vertex, part.num_vertices);
  };
  // The maxilla has zero jaw weight, and P only acts where the jaw weight is non-zero.
  EXPECT_EQ((rows(v, maxilla) - rows(m.v_template, maxilla)).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_GT((rows(v, mandible) - rows(m.v_template, mandible)).cwiseAbs().maxCoeff(), 1.0f);
}

TEST(Evaluate, GlobalRotationIsRigidAboutTheRootJoint) {
  RandomModelOptions o = small_options();
  o.pose_correctives = false;
  const SculptorModel m = make_random_model(o);
  ModelParams p;
  p.global_rot = Eigen::Vector3f(0.1f, 0.4f, -0.2f);
  ForwardBatch out = evaluate_batch(m, {p});
  const Eigen::Vector3d J0 = out.joints.row(0).head<3>().cast<double>().transpose();
  const Eigen::Matrix3d R = rodrigues(p.global_rot.cast<double>());
  const Eigen::Map<const VerticesF> v(out.vertices.data(), m.num_vertices(), 3);
  for (int i = 0; i < m.num_vertices(); i += 7) {
    const Eigen::Vector3d x = m.v_template.row(i).cast<double>().transpose();
    const Eigen::Vector3d expected = R * (x - J0) + J0;
    EXPECT_LT((v.row(i).cast<double>().transpose() - expected).norm(), 1e-4);
  }
}

TEST(Evaluate, JawTranslationShiftsTheMandibleInTheHeadFrame) {
  RandomModelOptions o = small_options();
  o.pose_correctives = false;
  const SculptorModel m = make_random_model(o);
  ModelParams p;
  p.jaw_trans = Eigen::Vector3f(0.0f, 0.0f, 3.0f);
  const VerticesF v = evaluate(m, p);
  const ModelPart& mandible = m.parts[m.find_part("mandible")];
  const Eigen::MatrixX3f d = v.middleRows(mandible.first_vertex, mandible.num_vertices) -
                             m.v_template.middleRows(mandible.first_vertex, mandible.num_vertices);
  EXPECT_LT((d.rowwise() - Eigen::RowVector3f(0, 0, 3)).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(Evaluate, RejectsOverLongAndNonFiniteParameters) {
  const SculptorModel m = make_random_model(small_options());
  ModelParams p;
  p.shape = Eigen::VectorXf::Zero(m.num_shape() + 1);
  EXPECT_THROW(evaluate(m, p), InvalidArgument);
  ModelParams q;
  q.jaw_rot(1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(evaluate(m, q), InvalidArgument);
}

TEST(Evaluate, ShortCoefficientVectorsArePaddedWithZeros) {
  const SculptorModel m = make_random_model(small_options());
  ModelParams a, b;
  a.shape = Eigen::VectorXf::Constant(1, 1.0f);
  b.shape = Eigen::VectorXf::Zero(m.num_shape());
  b.shape(0) = 1.0f;
  EXPECT_EQ(evaluate(m, a), evaluate(m, b));
}

}  // namespace
}  // namespace sculptor
