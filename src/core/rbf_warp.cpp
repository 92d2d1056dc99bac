#include "sculptor/core/rbf_warp.hpp"

#include <Eigen/LU>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/threads.hpp"

namespace sculptor {
namespace {

double kernel(const RbfWarpOptions& o, double r2) {
  return o.kernel == RbfKernel::ThinPlate ? std::sqrt(r2) : std::exp(-r2 / (2.0 * o.sigma_mm * o.sigma_mm));
}

}  // namespace

void RbfWarpOptions::validate() const {
  SCULPTOR_CHECK(std::isfinite(sigma_mm) && sigma_mm > 0, InvalidArgument,
                 "RbfWarpOptions.sigma_mm is {}, expected > 0", sigma_mm);
  SCULPTOR_CHECK(std::isfinite(ridge) && ridge >= 0, InvalidArgument, "RbfWarpOptions.ridge is {}, expected >= 0",
                 ridge);
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "RbfWarpOptions.threads is {}, expected >= 0", threads);
}

Eigen::Vector3d RbfWarp::displacement(const Eigen::Vector3d& p) const {
  Eigen::Vector3d d = affine.topRows<3>().transpose() * p + affine.row(3).transpose();
  for (Eigen::Index i = 0; i < centres.rows(); ++i)
    d += kernel(options, (centres.row(i).transpose() - p).squaredNorm()) * weights.row(i).transpose();
  return d;
}

Eigen::MatrixX3d RbfWarp::displacements(const Eigen::MatrixX3d& points) const {
  Eigen::MatrixX3d out(points.rows(), 3);
  const Eigen::Index n = points.rows();
#pragma omp parallel for schedule(static) num_threads(thread_count(options.threads))
  for (Eigen::Index v = 0; v < n; ++v) out.row(v) = displacement(points.row(v).transpose()).transpose();
  return out;
}

RbfWarp fit_rbf_warp(const Eigen::MatrixX3d& centres, const Eigen::MatrixX3d& displacements,
                     const RbfWarpOptions& options) {
  options.validate();
  const Eigen::Index n = centres.rows();
  SCULPTOR_CHECK(displacements.rows() == n, InvalidArgument, "fit_rbf_warp: {} centres but {} displacements", n,
                 displacements.rows());
  SCULPTOR_CHECK(n > 0, InvalidArgument, "fit_rbf_warp: no centres");
  SCULPTOR_CHECK(centres.allFinite() && displacements.allFinite(), InvalidArgument,
                 "fit_rbf_warp: centres or displacements are not finite");
  const Eigen::Index m = options.affine ? 4 : 0;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n + m, n + m);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) A(i, j) = kernel(options, (centres.row(i) - centres.row(j)).squaredNorm());
  A.topLeftCorner(n, n).diagonal().array() += options.ridge;
  if (m > 0) {
    for (Eigen::Index i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) A(i, n + c) = A(n + c, i) = centres(i, c);
      A(i, n + 3) = A(n + 3, i) = 1.0;
    }
  }
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n + m, 3);
  b.topRows(n) = displacements;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(A);
  SCULPTOR_CHECK(lu.isInvertible(), InvalidArgument,
                 "fit_rbf_warp: the system of {} centres is singular (coincident centres, or fewer than 4 "
                 "non-coplanar ones with the affine part)",
                 n);
  const Eigen::MatrixXd x = lu.solve(b);
  RbfWarp w;
  w.centres = centres;
  w.weights = x.topRows(n);
  if (m > 0) w.affine = x.bottomRows(4);
  w.options = options;
  return w;
}

}  // namespace sculptor
