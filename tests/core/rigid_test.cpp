// The one rigid fitter (core/rigid.hpp): weighted similarity Procrustes recovers a known motion,
// never reflects, follows the weights and rejects input that does not determine a rotation.
#include "sculptor/core/rigid.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

Eigen::MatrixX3d random_points(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-50, 50);
  Eigen::MatrixX3d P(n, 3);
  for (int i = 0; i < n; ++i) P.row(i) << u(rng), u(rng), u(rng);
  return P;
}

SimilarityTransform known_transform(double scale) {
  SimilarityTransform T;
  T.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  T.t = {12.5, -4.0, 30.0};
  T.s = scale;
  return T;
}

TEST(Procrustes, RecoversSimilarityTransform) {
  const Eigen::MatrixX3d src = random_points(40, 1);
  const auto truth = known_transform(1.37);
  const Eigen::MatrixX3d dst = truth.apply(src);
  const auto T = procrustes(src, dst, {}, {.with_scale = true});
  EXPECT_LE((T.R - truth.R).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LE((T.t - truth.t).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(T.s, truth.s, 1e-9);
  EXPECT_LE((T.apply(src) - dst).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Procrustes, RigidIgnoresScaleAndNeverReflects) {
  const Eigen::MatrixX3d src = random_points(30, 2);
  const auto truth = known_transform(1.0);
  const auto T = procrustes(src, truth.apply(src));
  EXPECT_DOUBLE_EQ(T.s, 1.0);
  EXPECT_LE((T.R - truth.R).cwiseAbs().maxCoeff(), 1e-9);
  // A mirrored target: the best proper rotation, det +1.
  Eigen::MatrixX3d mirrored = src;
  mirrored.col(0) *= -1;
  EXPECT_NEAR(procrustes(src, mirrored).R.determinant(), 1.0, 1e-12);
}

TEST(Procrustes, WeightsSelectTheInliers) {
  Eigen::MatrixX3d src = random_points(30, 3);
  const auto truth = known_transform(0.8);
  Eigen::MatrixX3d dst = truth.apply(src);
  Eigen::VectorXd w = Eigen::VectorXd::Ones(30);
  for (int i = 0; i < 5; ++i) {  // outliers with zero weight
    dst.row(i) += Eigen::RowVector3d(40, -30, 25);
    w(i) = 0.0;
  }
  const auto T = procrustes(src, dst, w, {.with_scale = true});
  EXPECT_LE((T.R - truth.R).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(T.s, 0.8, 1e-9);
  // Unweighted, the outliers pull it off.
  EXPECT_GT((procrustes(src, dst, {}, {.with_scale = true}).t - truth.t).norm(), 1.0);
}

TEST(Procrustes, RejectsBadInput) {
  const Eigen::MatrixX3d src = random_points(5, 4);
  EXPECT_THROW(procrustes(src, src.topRows(4)), InvalidArgument);
  EXPECT_THROW(procrustes(src.topRows(2), src.topRows(2)), InvalidArgument);
  Eigen::MatrixX3d line(4, 3);
  line << 0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3;
  EXPECT_THROW(procrustes(line, line), InvalidArgument);
  Eigen::MatrixX3d bad = src;
  bad(1, 1) = std::nan("");
  EXPECT_THROW(procrustes(bad, src), InvalidArgument);
  EXPECT_THROW(procrustes(src, src, Eigen::VectorXd::Constant(5, -1.0)), InvalidArgument);
}

TEST(SimilarityTransform, InverseAndComposition) {
  const auto A = known_transform(1.3);
  const auto I = A.inverse() * A;
  EXPECT_LE((I.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LE(I.t.norm(), 1e-12);
  EXPECT_NEAR(I.s, 1.0, 1e-12);
}

}  // namespace
}  // namespace sculptor
