#include "sculptor/core/rigid.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor {

Eigen::MatrixX3d SimilarityTransform::apply(const Eigen::MatrixX3d& points) const {
  Eigen::MatrixX3d out = (s * (points * R.transpose())).rowwise() + t.transpose();
  return out;
}

SimilarityTransform SimilarityTransform::inverse() const {
  SimilarityTransform inv;
  inv.R = R.transpose();
  inv.s = 1.0 / s;
  inv.t = -inv.s * (inv.R * t);
  return inv;
}

SimilarityTransform SimilarityTransform::operator*(const SimilarityTransform& other) const {
  SimilarityTransform c;
  c.R = R * other.R;
  c.s = s * other.s;
  c.t = s * (R * other.t) + t;
  return c;
}

Eigen::Matrix4d SimilarityTransform::matrix() const {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = s * R;
  M.topRightCorner<3, 1>() = t;
  return M;
}

SimilarityTransform procrustes(const Eigen::MatrixX3d& source, const Eigen::MatrixX3d& target,
                               const Eigen::VectorXd& weights, const ProcrustesOptions& options) {
  options.validate();
  const Eigen::Index n = source.rows();
  SCULPTOR_CHECK(target.rows() == n, InvalidArgument,
                 "procrustes: source has {} points, target has {}", n, target.rows());
  SCULPTOR_CHECK(n >= 3, InvalidArgument, "procrustes: {} point pairs, at least 3 are needed", n);
  SCULPTOR_CHECK(source.allFinite() && target.allFinite(), InvalidArgument,
                 "procrustes: non-finite point coordinates");
  Eigen::VectorXd w = weights.size() == 0 ? Eigen::VectorXd::Ones(n) : weights;
  SCULPTOR_CHECK(w.size() == n, InvalidArgument, "procrustes: {} weights for {} points", w.size(),
                 n);
  SCULPTOR_CHECK(w.allFinite() && (w.array() >= 0).all() && w.sum() > 0, InvalidArgument,
                 "procrustes: weights must be finite, non-negative and not all zero");
  const double wsum = w.sum();
  const Eigen::Vector3d mu_s = (source.transpose() * w) / wsum;
  const Eigen::Vector3d mu_t = (target.transpose() * w) / wsum;
  const Eigen::MatrixX3d xs = source.rowwise() - mu_s.transpose();
  const Eigen::MatrixX3d xt = target.rowwise() - mu_t.transpose();
  // Cross-covariance Sigma = sum w_i (t_i - mu_t)(s_i - mu_s)^T / W (Umeyama eq. 38).
  const Eigen::Matrix3d sigma = (xt.transpose() * w.asDiagonal() * xs) / wsum;
  const double var_s = (xs.rowwise().squaredNorm().transpose() * w)(0) / wsum;
  SCULPTOR_CHECK(var_s > 0, InvalidArgument, "procrustes: all source points coincide");
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  SCULPTOR_CHECK(sv(1) > 1e-12 * std::max(1.0, sv(0)), InvalidArgument,
                 "procrustes: the points are collinear; the rotation is undetermined");
  Eigen::Vector3d d = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) d(2) = -1;
  SimilarityTransform T;
  T.R = svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
  T.s = options.with_scale ? sv.dot(d) / var_s : 1.0;
  T.t = mu_t - T.s * (T.R * mu_s);
  SCULPTOR_CHECK(T.R.allFinite() && T.t.allFinite() && std::isfinite(T.s) && T.s > 0,
                 NumericalError, "procrustes: non-finite result");
  return T;
}

}  // namespace sculptor
