#include "sculptor/core/pca.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

TEST(Pca, RecoversKnownComponentsAndVariances) {
  // Samples along two orthogonal directions with standard deviations 3 and 1, plus an offset.
  const int N = 400, D = 5;
  Eigen::VectorXd u(D), w(D), offset(D);
  u << 1, 1, 0, 0, 0;
  w << 0, 0, 1, -1, 0;
  u.normalize();
  w.normalize();
  offset << 10, -2, 3, 0, 1;
  Eigen::MatrixXd X(N, D);
  for (int i = 0; i < N; ++i) {
    const double a = 3.0 * std::sin(0.37 * i) * std::sqrt(2.0),
                 b = std::cos(1.13 * i) * std::sqrt(2.0);
    X.row(i) = (offset + a * u + b * w).transpose();
  }
  const Pca p = pca(X, 2, true);
  EXPECT_NEAR(std::abs(p.components.col(0).dot(u)), 1.0, 1e-3);
  EXPECT_NEAR(std::abs(p.components.col(1).dot(w)), 1.0, 1e-3);
  EXPECT_NEAR(p.variance(0), 9.0, 0.3);
  EXPECT_NEAR(p.variance(1), 1.0, 0.05);
  EXPECT_NEAR((p.mean - X.colwise().mean().transpose()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((p.components.transpose() * p.components - Eigen::Matrix2d::Identity()).norm(), 0.0,
              1e-9);
  EXPECT_THROW(pca(X.topRows(3), 3, true), InvalidArgument);
}

TEST(Pca, UncentredKeepsTheOffsetAndEigenpairsDescend) {
  // Uncentred: the mean stays zero and the first component points along the offset.
  Eigen::MatrixXd X(4, 3);
  X << 2, 0, 0, 2.1, 0.1, 0, 1.9, -0.1, 0, 2, 0, 0.05;
  const Pca p = pca(X, 2, false);
  EXPECT_EQ(p.mean.norm(), 0.0);
  EXPECT_NEAR(std::abs(p.components(0, 0)), 1.0, 1e-2);
  EXPECT_GE(p.variance(0), p.variance(1));
  const SymmetricEigen e = symmetric_eigen_descending(Eigen::Vector3d(1, 5, 3).asDiagonal());
  EXPECT_DOUBLE_EQ(e.values(0), 5.0);
  EXPECT_DOUBLE_EQ(e.values(2), 1.0);
  EXPECT_NEAR(std::abs(e.vectors(1, 0)), 1.0, 1e-12);
}

}  // namespace
}  // namespace sculptor
