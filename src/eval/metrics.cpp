#include "sculptor/eval/metrics.hpp"

#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor::eval {
namespace {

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
