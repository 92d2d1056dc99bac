#include "sculptor/model/lbs.hpp"

#include <Eigen/LU>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rigid.hpp"
#include "sculptor/core/rotation.hpp"

namespace sculptor {

PoseFeature pose_feature(const Eigen::Matrix3d& R) {
  const Eigen::Matrix3d A = R - Eigen::Matrix3d::Identity();
  PoseFeature f;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) f(3 * r + c) = A(r, c);
  return f;
}

JawPose jaw_pose_from_rotation(const Eigen::Matrix3d& R, const Eigen::Vector3d& joint,
                               const Eigen::Vector3d& jaw_trans) {
  JawPose p;
  p.R = R;
  p.A = R - Eigen::Matrix3d::Identity();
  p.J = joint;
  p.t = jaw_trans;
  p.f = pose_feature(R);
  return p;
}

JawPose jaw_pose(const Eigen::Vector3d& jaw_rot, const Eigen::Vector3d& joint,
                 const Eigen::Vector3d& jaw_trans) {
  return jaw_pose_from_rotation(rodrigues(jaw_rot), joint, jaw_trans);
}

JawPoseDerivatives jaw_pose_derivatives(const Eigen::Vector3d& jaw_rot, const JawPose& pose) {
  JawPoseDerivatives d;
  rotation_derivatives(jaw_rot, pose.R, d.dR);
  for (int i = 0; i < 3; ++i)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) d.df[i](3 * a + b) = d.dR[i](a, b);
  return d;
}

Eigen::Vector3d jaw_joint(const SculptorModel& m, const Eigen::VectorXd& X) {
  SCULPTOR_CHECK(X.size() == 3 * static_cast<Eigen::Index>(m.joint_regressor.cols()),
                 InvalidArgument, "jaw_joint: {} values for a regressor of {} vertices", X.size(),
                 m.joint_regressor.cols());
  Eigen::Vector3d J = Eigen::Vector3d::Zero();
  for (Eigen::SparseMatrix<float, Eigen::RowMajor>::InnerIterator it(m.joint_regressor, kJawJoint);
       it; ++it)
    J += static_cast<double>(it.value()) * X.segment<3>(3 * it.col());
  return J;
}

JawPose mandible_jaw_pose(const SculptorModel& m, const Eigen::VectorXd& X,
                          const Eigen::VectorXd& Y) {
  const int p = m.find_part("mandible");
  SCULPTOR_CHECK(p >= 0, InvalidArgument, "mandible_jaw_pose: the model has no part 'mandible'");
  SCULPTOR_CHECK(X.size() == 3 * m.num_vertices() && Y.size() == X.size(), InvalidArgument,
                 "mandible_jaw_pose: {} and {} values for a model of {} vertices", X.size(),
                 Y.size(), m.num_vertices());
  const ModelPart& mand = m.parts[static_cast<std::size_t>(p)];
  Eigen::MatrixX3d src(mand.num_vertices, 3), dst(mand.num_vertices, 3);
  for (int v = 0; v < mand.num_vertices; ++v) {
    src.row(v) = X.segment<3>(3 * (mand.first_vertex + v)).transpose();
    dst.row(v) = Y.segment<3>(3 * (mand.first_vertex + v)).transpose();
  }
  const SimilarityTransform T = procrustes(src, dst);
  const Eigen::Vector3d J = jaw_joint(m, X);
  return jaw_pose_from_rotation(T.R, J, T.t + T.R * J - J);  // R x + tau = R (x - J) + J + t
}

Eigen::Vector3d unskin_vertex(const JawPose& p, const Eigen::Vector3d& y, double w) {
  const Eigen::Matrix3d M = skin_jacobian(p, w);  // y = M u + w (t - A J)
  return M.partialPivLu().solve(y - w * (p.t - p.A * p.J));
}

}  // namespace sculptor
