#include "sculptor/eval/metrics.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor::eval {
namespace {

using Tree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixX3d, 3>;

// Mean and maximum distance from every row of `from` to its nearest row of `to`.
std::pair<double, double> directed(const Eigen::MatrixX3d& from, const Tree& to) {
  double sum = 0, worst = 0;
#pragma omp parallel for reduction(+ : sum) reduction(max : worst) schedule(static)
  for (Eigen::Index i = 0; i < from.rows(); ++i) {
    const Eigen::RowVector3d p = from.row(i);
    Eigen::Index idx = 0;
    double d2 = 0;
    to.query(p.data(), 1, &idx, &d2);
    const double d = std::sqrt(d2);
    sum += d;
    worst = std::max(worst, d);
  }
  return {sum / static_cast<double>(from.rows()), worst};
}

// Two-sided 97.5 % Student t quantiles for 1..30 degrees of freedom; 1.96 beyond.
double t975(int dof) {
  static const double q[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                             2.201,  2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                             2.080,  2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  return dof >= 1 && dof <= 30 ? q[dof - 1] : 1.96;
}

}  // namespace

Eigen::VectorXd vertex_distances(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  SCULPTOR_CHECK(a.size() == b.size() && a.size() % 3 == 0, InvalidArgument,
                 "vertex_distances: sizes {} and {} differ or are not 3 x vertices", a.size(),
                 b.size());
  const Eigen::Index n = a.size() / 3;
  Eigen::VectorXd d(n);
  for (Eigen::Index v = 0; v < n; ++v) d(v) = (a.segment<3>(3 * v) - b.segment<3>(3 * v)).norm();
  return d;
}

ErrorStats error_stats(const Eigen::VectorXd& d) {
  SCULPTOR_CHECK(d.size() > 0 && d.allFinite(), InvalidArgument,
                 "error_stats: {} distances, expected a non-empty finite set", d.size());
  return {d.mean(), std::sqrt(d.squaredNorm() / static_cast<double>(d.size())), d.maxCoeff()};
}

SurfaceDistance surface_distance(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
  SCULPTOR_CHECK(a.rows() > 0 && b.rows() > 0, InvalidArgument,
                 "surface_distance: empty point set ({} and {} points)", a.rows(), b.rows());
  SCULPTOR_CHECK(a.allFinite() && b.allFinite(), InvalidArgument,
                 "surface_distance: non-finite coordinates");
  const Tree ta(3, std::cref(a)), tb(3, std::cref(b));
  ta.index->buildIndex();
  tb.index->buildIndex();
  const auto [ab_mean, ab_max] = directed(a, tb);
  const auto [ba_mean, ba_max] = directed(b, ta);
  return {0.5 * (ab_mean + ba_mean), std::max(ab_max, ba_max)};
}

MeanCi mean_ci95(const std::vector<double>& v) {
  MeanCi out;
  out.n = static_cast<int>(v.size());
  if (v.empty()) return out;
  double s = 0;
  for (double x : v) s += x;
  out.mean = s / out.n;
  if (out.n < 2) return out;
  double ss = 0;
  for (double x : v) ss += (x - out.mean) * (x - out.mean);
  out.half_width = t975(out.n - 1) * std::sqrt(ss / (out.n - 1) / out.n);
  return out;
}

double pearson_correlation(const std::vector<double>& x, const std::vector<double>& y) {
  SCULPTOR_CHECK(x.size() == y.size() && x.size() >= 2, InvalidArgument,
                 "pearson_correlation: {} and {} values, expected equal counts >= 2", x.size(),
                 y.size());
  const double n = static_cast<double>(x.size());
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    mx += x[i] / n;
    my += y[i] / n;
  }
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0.0;  // constant input: no correlation
}

}  // namespace sculptor::eval
