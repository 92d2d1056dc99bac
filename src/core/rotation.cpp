#include "sculptor/core/rotation.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace sculptor {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d K;
  K << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return K;
}

Eigen::Matrix3d rodrigues(const Eigen::Vector3d& axis_angle) {
  const double angle = axis_angle.norm();
  const Eigen::Matrix3d K = skew(axis_angle);
  if (angle < 1e-6) {
    // Series of exp([r]x) to second order; the error is O(angle^3) < 1e-18.
    return Eigen::Matrix3d::Identity() + K + 0.5 * K * K;
  }
  const double a = std::sin(angle) / angle;
  const double b = (1.0 - std::cos(angle)) / (angle * angle);
  return Eigen::Matrix3d::Identity() + a * K + b * K * K;
}

Eigen::Vector3d axis_angle_from_rotation(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

void rotation_derivatives(const Eigen::Vector3d& r, const Eigen::Matrix3d& R, Eigen::Matrix3d dR[3]) {
  const double n2 = r.squaredNorm();
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d e = Eigen::Vector3d::Unit(i);
    if (n2 < 1e-16) {
      dR[i] = skew(e);
    } else {
      dR[i] = (r(i) * skew(r) + skew(r.cross((Eigen::Matrix3d::Identity() - R) * e))) / n2 * R;
    }
  }
}

}  // namespace sculptor
