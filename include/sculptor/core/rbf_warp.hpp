#pragma once
// A smooth space warp that interpolates displacements given at scattered centres:
//   d(p) = A^T [p; 1] + sum_i w_i phi(|p - c_i|)
// with phi(r) = r (the 3-D thin-plate spline, biharmonic, plus an affine part A) or a Gaussian
// exp(-r^2 / 2 sigma^2) (no affine part unless asked: the warp then fades to zero away from
// the centres). Used to carry landmark moves onto meshes of another topology (real templates,
// surgery soft-tissue response).
//
//   const auto w = sculptor::fit_rbf_warp(c, d);   // c, d: [n, 3]
//   const Eigen::MatrixX3d moved = V + w.displacements(V);
#include <Eigen/Core>

namespace sculptor {

enum class RbfKernel { ThinPlate, Gaussian };

struct RbfWarpOptions {
  RbfKernel kernel = RbfKernel::ThinPlate;
  double sigma_mm = 14.0;  // Gaussian width
  double ridge = 0.0;      // added to the kernel's diagonal: 0 interpolates exactly
  bool affine = true;      // the affine part (thin plate: needed for a well-posed system)
  int threads = 0;         // 0 = all (OpenMP) for displacements()
  void validate() const;   // throws InvalidArgument naming the field
};

struct RbfWarp {
  Eigen::MatrixX3d centres;
  Eigen::MatrixX3d weights;          // w_i, one row per centre
  Eigen::Matrix<double, 4, 3> affine = Eigen::Matrix<double, 4, 3>::Zero();  // rows x, y, z, 1
  RbfWarpOptions options;

  Eigen::Vector3d displacement(const Eigen::Vector3d& p) const;
  Eigen::MatrixX3d displacements(const Eigen::MatrixX3d& points) const;  // one row per point
};

// Fits the warp (dense solve, O(n^3): fine to a few thousand centres). Throws InvalidArgument
// on mismatched or non-finite input, and when the system is singular (e.g. coincident centres
// without a ridge, or fewer than 4 non-coplanar centres with the affine part).
RbfWarp fit_rbf_warp(const Eigen::MatrixX3d& centres, const Eigen::MatrixX3d& displacements,
                     const RbfWarpOptions& options = {});

}  // namespace sculptor
