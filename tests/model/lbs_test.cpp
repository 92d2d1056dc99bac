// The double-precision LBS (model/lbs.hpp): it is the forward pass's, its derivatives are the
// finite differences of it, unskin_vertex inverts it and mandible_jaw_pose recovers a jaw pose.
#include "sculptor/model/lbs.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/random_model.hpp"

namespace sculptor {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

SculptorModel small_model() {
  RandomModelOptions o;
  o.mandible_rows = 10, o.mandible_cols = 11;
  o.maxilla_rows = 10, o.maxilla_cols = 12;
  o.face_rows = 14, o.face_cols = 15;
  o.num_shape = 4, o.num_trait = 2;
  o.seed = 3;
  return make_random_model(o);
}

Eigen::VectorXd flat(const VerticesF& v) {
  return Eigen::Map<const Eigen::VectorXf>(v.data(), v.size()).cast<double>();
}

const Vec3 kJawRot(0.28, 0.05, -0.04);  // 16 degrees open, small yaw and roll
const Vec3 kJawTrans(0.7, -0.4, 1.2);

// A generic vertex and pose for the derivative checks.
struct Case {
  Vec3 x{3.0, -42.0, 61.0};
  double w = 0.37;
  PoseCorrectives P;
  Vec3 J{1.5, -20.0, 10.0};
  Case() {
    std::mt19937 rng(7);
    std::normal_distribution<double> n(0.0, 2.0);
    for (int i = 0; i < P.size(); ++i) P.data()[i] = n(rng);
  }
  Vec3 y(const Vec3& r, const Vec3& t, const Vec3& joint, double wv,
         const PoseCorrectives& Pv) const {
    const JawPose p = jaw_pose(r, joint, t);
    return skin_vertex(p, corrected_vertex(x, Pv, p.f), wv);
  }
};

constexpr double kStep = 1e-6;

TEST(Lbs, PoseFeatureIsRowMajorRMinusIdentity) {
  EXPECT_EQ(pose_feature(Mat3::Identity()), PoseFeature::Zero());
  const Mat3 R = rodrigues(kJawRot);
  const PoseFeature f = pose_feature(R);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(f(3 * r + c), R(r, c) - (r == c ? 1.0 : 0.0));
}

// skin_vertex on the shaped template with the model's W and P is the float forward pass.
TEST(Lbs, SkinVertexIsTheForwardPass) {
  const SculptorModel m = small_model();
  ModelParams p;
  p.shape = Eigen::VectorXf::Constant(4, 0.6f);
  p.trait = Eigen::VectorXf::Constant(2, -0.4f);
  p.jaw_rot = kJawRot.cast<float>();
  p.jaw_trans = kJawTrans.cast<float>();
  const Eigen::VectorXd want = flat(evaluate(m, p));
  const Eigen::VectorXd X = flat(shaped_template(m, p));
  const JawPose pose =
      jaw_pose(p.jaw_rot.cast<double>(), jaw_joint(m, X), p.jaw_trans.cast<double>());
  double worst = 0;
  for (int v = 0; v < m.num_vertices(); ++v) {
    const PoseCorrectives P = m.posedirs.middleRows<3>(3 * v).cast<double>();
    const double wj = m.lbs_weights(v, kJawJoint), wr = m.lbs_weights(v, kRootJoint);
    const Vec3 y = skin_vertex(pose, corrected_vertex(X.segment<3>(3 * v), P, pose.f), wj, wr + wj);
    worst = std::max(worst, (y - want.segment<3>(3 * v)).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-3);  // float32 model arrays
}

TEST(Lbs, ForwardDerivativesAreTheFiniteDifferences) {
  const Case k;
  const JawPose p = jaw_pose(kJawRot, k.J, kJawTrans);
  const JawPoseDerivatives d = jaw_pose_derivatives(kJawRot, p);
  const Vec3 u = corrected_vertex(k.x, k.P, p.f);
  const Mat3 M = skin_jacobian(p, k.w);
  for (int i = 0; i < 3; ++i) {
    const Vec3 e = kStep * Vec3::Unit(i);
    const Vec3 fd_r =
        (k.y(kJawRot + e, kJawTrans, k.J, k.w, k.P) - k.y(kJawRot - e, kJawTrans, k.J, k.w, k.P)) /
        (2 * kStep);
    EXPECT_LT((skin_rotation_derivative(p, d, i, u, k.w, M, k.P) - fd_r).norm(), 1e-6) << i;
    // dy/du: u moves with x.
    const Vec3 fd_u = (skin_vertex(p, u + e, k.w) - skin_vertex(p, u - e, k.w)) / (2 * kStep);
    EXPECT_LT((M.col(i) - fd_u).norm(), 1e-8) << i;
  }
  const Vec3 fd_w = (k.y(kJawRot, kJawTrans, k.J, k.w + kStep, k.P) -
                     k.y(kJawRot, kJawTrans, k.J, k.w - kStep, k.P)) /
                    (2 * kStep);
  EXPECT_LT((jaw_displacement(p, u) - fd_w).norm(), 1e-6);
  const auto DP = skin_corrective_jacobian(p, M);
  for (int j = 0; j < 3 * kNumPoseFeatures; ++j) {
    PoseCorrectives Pp = k.P, Pm = k.P;
    Pp.data()[j] += kStep;
    Pm.data()[j] -= kStep;
    const Vec3 fd =
        (k.y(kJawRot, kJawTrans, k.J, k.w, Pp) - k.y(kJawRot, kJawTrans, k.J, k.w, Pm)) /
        (2 * kStep);
    EXPECT_LT((DP.col(j) - fd).norm(), 1e-8) << j;
  }
  // The weight sum s scales u.
  EXPECT_LT((skin_vertex(p, u, k.w, 0.9) - (skin_vertex(p, u, k.w) - 0.1 * u)).norm(), 1e-12);
  EXPECT_LT((skin_jacobian(p, k.w, 0.9) - (M - 0.1 * Mat3::Identity())).norm(), 1e-15);
}

// The reverse mode gives the gradient of E = g . y with respect to r, t, J, u and w.
TEST(Lbs, BackwardIsTheGradient) {
  const Case k;
  const Vec3 g(0.3, -1.1, 0.8);
  const JawPose p = jaw_pose(kJawRot, k.J, kJawTrans);
  const Vec3 u = corrected_vertex(k.x, k.P, p.f);
  Mat3 gA = Mat3::Zero();
  Vec3 gJ = Vec3::Zero(), gt = Vec3::Zero();
  const Vec3 gu = skin_vertex_backward(p, u, k.w, g, gA, gJ, gt);
  add_feature_gradient(k.P.transpose() * gu, gA);
  const Vec3 gr = rotation_gradient(jaw_pose_derivatives(kJawRot, p), gA);
  auto E = [&](const Vec3& r, const Vec3& t, const Vec3& J) {
    return g.dot(k.y(r, t, J, k.w, k.P));
  };
  for (int i = 0; i < 3; ++i) {
    const Vec3 e = kStep * Vec3::Unit(i);
    EXPECT_NEAR(gr(i),
                (E(kJawRot + e, kJawTrans, k.J) - E(kJawRot - e, kJawTrans, k.J)) / (2 * kStep),
                1e-6);
    EXPECT_NEAR(gt(i),
                (E(kJawRot, kJawTrans + e, k.J) - E(kJawRot, kJawTrans - e, k.J)) / (2 * kStep),
                1e-6);
    EXPECT_NEAR(gJ(i),
                (E(kJawRot, kJawTrans, k.J + e) - E(kJawRot, kJawTrans, k.J - e)) / (2 * kStep),
                1e-6);
    EXPECT_NEAR(gu(i), g.dot(skin_vertex(p, u + e, k.w) - skin_vertex(p, u - e, k.w)) / (2 * kStep),
                1e-6);
  }
  EXPECT_NEAR(g.dot(jaw_displacement(p, u)),
              g.dot(skin_vertex(p, u, k.w + kStep) - skin_vertex(p, u, k.w - kStep)) / (2 * kStep),
              1e-6);
}

TEST(Lbs, UnskinInvertsSkin) {
  const Case k;
  const JawPose p = jaw_pose(kJawRot, k.J, kJawTrans);
  for (const double w : {0.0, 0.37, 1.0}) {
    const Vec3 u = corrected_vertex(k.x, k.P, p.f);
    EXPECT_LT((unskin_vertex(p, skin_vertex(p, u, w), w) - u).norm(), 1e-12) << w;
  }
}

// The mandible of a posed model instance gives back the pose (exact up to float rounding), about
// the rest pose's joint.
TEST(Lbs, MandibleJawPoseRecoversTheJawPose) {
  SculptorModel m = small_model();
  m.posedirs.setZero();  // a rigid mandible
  ModelParams p;
  p.shape = Eigen::VectorXf::Constant(4, -0.5f);
  p.jaw_rot = kJawRot.cast<float>();
  p.jaw_trans = kJawTrans.cast<float>();
  const Eigen::VectorXd posed = flat(evaluate(m, p));
  const Eigen::VectorXd rest = flat(shaped_template(m, p));
  const JawPose got = mandible_jaw_pose(m, rest, posed);
  EXPECT_LT((axis_angle_from_rotation(got.R) - p.jaw_rot.cast<double>()).norm(), 1e-5);
  EXPECT_LT((got.t - p.jaw_trans.cast<double>()).norm(), 1e-4);
  EXPECT_LT((got.J - jaw_joint(m, rest)).norm(), 1e-12);
  EXPECT_THROW(mandible_jaw_pose(m, rest, rest.head(9)), InvalidArgument);
}

}  // namespace
}  // namespace sculptor
