#pragma once
// Rotations as axis-angle vectors (radians), the pose parameterisation of the model.
#include <Eigen/Core>

namespace sculptor {

// R = exp([r]x). Exact at r = 0 (identity) and free of NaN for every finite r: below 1e-6 rad
// the series form I + [r]x + [r]x^2/2 is used. The official SCULPTOR layer divides by
// ||r + 1e-8||, which is NaN for r = (-1e-8, -1e-8, -1e-8); this function is not.
Eigen::Matrix3d rodrigues(const Eigen::Vector3d& axis_angle);

// Inverse of rodrigues: the axis-angle vector with angle in [0, pi].
Eigen::Vector3d axis_angle_from_rotation(const Eigen::Matrix3d& R);

// The cross-product matrix [v]x.
Eigen::Matrix3d skew(const Eigen::Vector3d& v);

// dR/dr_i (i = 0, 1, 2) of R = rodrigues(r), given that R (Gallego & Yezzi 2015, eq. (9));
// [e_i]x at r = 0.
void rotation_derivatives(const Eigen::Vector3d& r, const Eigen::Matrix3d& R, Eigen::Matrix3d dR[3]);

}  // namespace sculptor
