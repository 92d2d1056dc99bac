#pragma once
// The model's linear blend skinning with the root at rest, in double precision, and its
// derivatives: the one place where the pose fit (PoseFitter, fit.hpp) and the pose learners
// (pose_learning.hpp, joint_pose_learning.hpp) pose a vertex and differentiate it. Two joints,
// root and jaw (parents [-1, 0]); the jaw rotates by R about the jaw joint J (the condyle
// midpoint, J = Jreg X) and translates by t. A vertex x with jaw weight w, root weight w_r and
// pose correctives P_v (3 x 9, the model's posedirs rows) poses as (paper eq. (2))
//   u = x + P_v f,             f = vec(R - I), row-major (the pose feature)
//   y = s u + w (A (u - J) + t),  A = R - I,  s = w_r + w   (= w_r u + w (R (u - J) + J + t))
// s is 1 where the weights sum to 1 (the learners assume it; the fit takes the model's W as is).
// The batched float forward pass of every parameter (root pose, expressions) is ModelEvaluator
// (evaluate.hpp): it skins through 3 x 4 matrices for speed, and tests/model/fit_test.cpp and
// tests/model/lbs_test.cpp check the two against each other.
//
// The per-vertex functions are inline: they sit in the inner loops of the fit and the learners.
#include <Eigen/Core>

#include "sculptor/model/model.hpp"

namespace sculptor {

using PoseFeature = Eigen::Matrix<double, kNumPoseFeatures, 1>;
using PoseCorrectives = Eigen::Matrix<double, 3, kNumPoseFeatures>;  // P_v, one vertex's rows of P

// f = vec(R - I), row-major: what the pose correctives P multiply.
PoseFeature pose_feature(const Eigen::Matrix3d& R);

// The jaw's pose with what posing a vertex needs.
struct JawPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();  // R - I
  Eigen::Vector3d J = Eigen::Vector3d::Zero();  // the jaw joint, centre of the rotation (mm)
  Eigen::Vector3d t = Eigen::Vector3d::Zero();  // the jaw translation (mm)
  PoseFeature f = PoseFeature::Zero();          // pose_feature(R)
};

// The pose of axis-angle jaw_rot (rad, rodrigues) about `joint`, translated by jaw_trans.
JawPose jaw_pose(const Eigen::Vector3d& jaw_rot, const Eigen::Vector3d& joint,
                 const Eigen::Vector3d& jaw_trans);
// The same from the rotation matrix.
JawPose jaw_pose_from_rotation(const Eigen::Matrix3d& R, const Eigen::Vector3d& joint,
                               const Eigen::Vector3d& jaw_trans);

// d/dr_i (i = 0, 1, 2) of R and of f, r the axis-angle of the pose (rotation_derivatives).
struct JawPoseDerivatives {
  Eigen::Matrix3d dR[3];
  PoseFeature df[3];
};
JawPoseDerivatives jaw_pose_derivatives(const Eigen::Vector3d& jaw_rot, const JawPose& pose);

// J = Jreg X: the jaw joint of the vertices X (3V, the model's order), by the model's regressor.
Eigen::Vector3d jaw_joint(const SculptorModel& model, const Eigen::VectorXd& X);

// The jaw pose that carries the mandible of X (3V, jaw at rest) onto the mandible of Y (3V,
// the same topology): its rigid motion (procrustes, core/rigid.hpp) x -> R x + tau, written
// about J = jaw_joint(X) as R (x - J) + J + t. Exact where the mandible moved rigidly.
JawPose mandible_jaw_pose(const SculptorModel& model, const Eigen::VectorXd& X,
                          const Eigen::VectorXd& Y);

// u = x + P f. P: 3 x 9, either storage order.
template <typename Derived>
Eigen::Vector3d corrected_vertex(const Eigen::Vector3d& x, const Eigen::MatrixBase<Derived>& P,
                                 const PoseFeature& f) {
  return x + P * f;
}

// A (u - J) + t: the jaw's displacement of u, and dy/dw.
inline Eigen::Vector3d jaw_displacement(const JawPose& p, const Eigen::Vector3d& u) {
  return p.A * (u - p.J) + p.t;
}

// y of u with jaw weight w, s = 1.
inline Eigen::Vector3d skin_vertex(const JawPose& p, const Eigen::Vector3d& u, double w) {
  return u + w * jaw_displacement(p, u);
}
// y of u with jaw weight w and weight sum s.
inline Eigen::Vector3d skin_vertex(const JawPose& p, const Eigen::Vector3d& u, double w, double s) {
  return s * u + w * jaw_displacement(p, u);
}

// M = dy/du = I + w A (s = 1): also dy/dx, and, with f, dy/dP (skin_corrective_jacobian).
inline Eigen::Matrix3d skin_jacobian(const JawPose& p, double w) {
  return Eigen::Matrix3d::Identity() + w * p.A;
}
// M = dy/du = s I + w A.
inline Eigen::Matrix3d skin_jacobian(const JawPose& p, double w, double s) {
  return s * Eigen::Matrix3d::Identity() + w * p.A;
}

// dy/dr_i = w dR_i (u - J) + M P df_i, M = skin_jacobian. (dy/dt = w I, dy/dJ = -w A.)
template <typename Derived>
Eigen::Vector3d skin_rotation_derivative(const JawPose& p, const JawPoseDerivatives& d, int i,
                                         const Eigen::Vector3d& u, double w,
                                         const Eigen::Matrix3d& M,
                                         const Eigen::MatrixBase<Derived>& P) {
  return w * d.dR[i] * (u - p.J) + M * (P * d.df[i]);
}

// dy/dvec(P), vec column-major (entry P(c, k) at 3 k + c): column block k is f_k M.
inline Eigen::Matrix<double, 3, 3 * kNumPoseFeatures> skin_corrective_jacobian(
    const JawPose& p, const Eigen::Matrix3d& M) {
  Eigen::Matrix<double, 3, 3 * kNumPoseFeatures> D;
  for (int k = 0; k < kNumPoseFeatures; ++k) D.middleCols<3>(3 * k) = p.f(k) * M;
  return D;
}

// Reverse mode of skin_vertex (s = 1): given gy = dE/dy, adds this vertex's share of dE/dA
// (through A (u - J) only), dE/dJ and dE/dt, and returns dE/du. dE/dw = gy . jaw_displacement,
// dE/dP = dE/du f^T, and dE/df = P^T dE/du goes into dE/dA by add_feature_gradient.
inline Eigen::Vector3d skin_vertex_backward(const JawPose& p, const Eigen::Vector3d& u, double w,
                                            const Eigen::Vector3d& gy, Eigen::Matrix3d& gA,
                                            Eigen::Vector3d& gJ, Eigen::Vector3d& gt) {
  const Eigen::Vector3d gu = gy + w * (p.A.transpose() * gy);
  gt += w * gy;
  gJ -= w * (p.A.transpose() * gy);
  gA += w * gy * (u - p.J).transpose();
  return gu;
}

// dE/dA += dE/df (f = vec(A), row-major).
inline void add_feature_gradient(const PoseFeature& gf, Eigen::Matrix3d& gA) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) gA(r, c) += gf(3 * r + c);
}

// dE/dr_i = <dE/dA, dR_i> (A = R - I).
inline Eigen::Vector3d rotation_gradient(const JawPoseDerivatives& d, const Eigen::Matrix3d& gA) {
  Eigen::Vector3d g;
  for (int i = 0; i < 3; ++i) g(i) = (gA.array() * d.dR[i].array()).sum();
  return g;
}

// u of a posed vertex y (skin_vertex inverted, s = 1): M u = y - w (t - A J).
Eigen::Vector3d unskin_vertex(const JawPose& p, const Eigen::Vector3d& y, double w);

}  // namespace sculptor
