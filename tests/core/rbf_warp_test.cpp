#include "sculptor/core/rbf_warp.hpp"

#include <gtest/gtest.h>

#include <random>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

Eigen::MatrixX3d random_points(int n, std::uint32_t seed, double half) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-half, half);
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) p(i, c) = u(rng);
  return p;
}

TEST(RbfWarp, ThinPlateInterpolatesAtTheCentres) {
  const Eigen::MatrixX3d c = random_points(60, 1, 50);
  const Eigen::MatrixX3d d = random_points(60, 2, 3);
  const RbfWarp w = fit_rbf_warp(c, d);
  EXPECT_LT((w.displacements(c) - d).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(RbfWarp, ThinPlateReproducesAnAffineMoveExactly) {
  // The affine part takes an affine field without bending: anywhere in space, not just at the centres.
  const Eigen::MatrixX3d c = random_points(30, 3, 50);
  Eigen::Matrix3d M;
  M << 1.05, 0.02, 0, -0.01, 0.97, 0.03, 0, 0.01, 1.02;
  const Eigen::RowVector3d t(1.5, -2, 0.5);
  const Eigen::MatrixX3d d = ((c * M.transpose()).rowwise() + t) - c;
  const RbfWarp w = fit_rbf_warp(c, d);
  const Eigen::MatrixX3d q = random_points(100, 4, 80);
  const Eigen::MatrixX3d expect = ((q * M.transpose()).rowwise() + t) - q;
  EXPECT_LT((w.displacements(q) - expect).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(w.weights.cwiseAbs().maxCoeff(), 1e-8);
}

TEST(RbfWarp, GaussianWithoutAffineFadesAwayFromTheCentres) {
  const Eigen::MatrixX3d c = random_points(10, 5, 10);
  const Eigen::MatrixX3d d = random_points(10, 6, 2);
  RbfWarpOptions o;
  o.kernel = RbfKernel::Gaussian;
  o.affine = false;
  o.sigma_mm = 5;
  const RbfWarp w = fit_rbf_warp(c, d, o);
  EXPECT_LT((w.displacements(c) - d).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT(w.displacement(Eigen::Vector3d(200, 0, 0)).norm(), 1e-12);
}

TEST(RbfWarp, BadInputIsRefused) {
  const Eigen::MatrixX3d c = random_points(5, 7, 10);
  EXPECT_THROW(fit_rbf_warp(c, Eigen::MatrixX3d::Zero(4, 3)), InvalidArgument);
  Eigen::MatrixX3d twice(2, 3);
  twice << 1, 2, 3, 1, 2, 3;
  RbfWarpOptions o;
  o.kernel = RbfKernel::Gaussian;
  o.affine = false;
  EXPECT_THROW(fit_rbf_warp(twice, Eigen::MatrixX3d::Zero(2, 3), o), InvalidArgument);
  Eigen::MatrixX3d nan = c;
  nan(0, 0) = std::nan("");
  EXPECT_THROW(fit_rbf_warp(nan, c), InvalidArgument);
  o.sigma_mm = 0;
  EXPECT_THROW(fit_rbf_warp(c, c, o), InvalidArgument);
}

}  // namespace
}  // namespace sculptor
