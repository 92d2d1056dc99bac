#include "sculptor/core/rotation.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

namespace sculptor {
namespace {

TEST(Rodrigues, IdentityAtZero) {
  EXPECT_EQ(rodrigues(Eigen::Vector3d::Zero()), Eigen::Matrix3d::Identity());
}

TEST(Rodrigues, NoNaNWhereTheOfficialLayerHasOne) {
  // The official layer computes the angle as ||r + 1e-8||, which is 0 here, and divides by it.
  const Eigen::Matrix3d R = rodrigues(Eigen::Vector3d::Constant(-1e-8));
  ASSERT_TRUE(R.allFinite());
  EXPECT_LT((R - Eigen::Matrix3d::Identity()).norm(), 1e-7);
  EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-15);
}

TEST(Rodrigues, MatchesEigenAngleAxisOverAllScales) {
  for (double angle : {1e-9, 1e-7, 1e-6, 1e-5, 1e-3, 0.1, 0.5, 1.0, 3.0}) {
    const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
    const Eigen::Matrix3d expected = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    EXPECT_LT((rodrigues(angle * axis) - expected).cwiseAbs().maxCoeff(), 1e-15) << angle;
  }
}

TEST(Rodrigues, AxisAngleRoundTrip) {
  const Eigen::Vector3d r(0.2, -0.4, 0.1);
  EXPECT_LT((axis_angle_from_rotation(rodrigues(r)) - r).norm(), 1e-12);
}

}  // namespace
}  // namespace sculptor
