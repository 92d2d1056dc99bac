#include "sculptor/eval/curves.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/core/pca.hpp"

namespace sculptor::eval {
namespace {

void mean_sd(const std::vector<double>& v, double& mean, double& sd) {
  mean = 0;
  for (double x : v) mean += x / static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - mean) * (x - mean);
  sd = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0.0;
}

}  // namespace

void CurveOptions::validate() const {
  SCULPTOR_CHECK(max_components == -1 || max_components >= 1, InvalidArgument,
                 "CurveOptions.max_components is {}, expected -1 or >= 1", max_components);
  SCULPTOR_CHECK(specificity_samples >= 1, InvalidArgument,
                 "CurveOptions.specificity_samples is {}, expected >= 1", specificity_samples);
}

SpaceCurves space_curves(const Eigen::MatrixXd& X, bool centred, const CurveOptions& o) {
  o.validate();
  const Eigen::Index N = X.rows();
  SCULPTOR_CHECK(N >= 3, InvalidArgument, "space_curves: {} samples, expected >= 3", N);
  SCULPTOR_CHECK(X.allFinite(), InvalidArgument, "space_curves: the samples contain NaN or Inf");
  const double V = static_cast<double>(X.cols()) / 3.0;
  const Eigen::MatrixXd G = X * X.transpose();

  // Full space (compactness, specificity): centred Gram K = C G C.
  Eigen::MatrixXd K = G;
  if (centred) {
    const Eigen::VectorXd r = G.rowwise().mean();
    K = G - r.replicate(1, N) - r.transpose().replicate(N, 1) + Eigen::MatrixXd::Constant(N, N, r.mean());
  }
  const SymmetricEigen full = symmetric_eigen_descending(K);
  const int available = static_cast<int>(centred ? N - 1 : N);
  const int kmax = o.max_components == -1 ? available : std::min(o.max_components, available);
  const double dof = centred ? static_cast<double>(N - 1) : static_cast<double>(N);
  const double total = full.values.sum();

  SpaceCurves out;
  double cum = 0;
  for (int k = 1; k <= kmax; ++k) {
    out.components.push_back(k);
    cum += full.values(k - 1);
    out.compactness.push_back(total > 0 ? cum / total : 0.0);
  }

  // Generalization: leave scan i out, learn from the other m = N - 1.
  const Eigen::Index m = N - 1;
  const int kgen = std::min<int>(kmax, static_cast<int>(centred ? m - 1 : m));
  std::vector<std::vector<double>> gen(static_cast<std::size_t>(kmax));
  for (Eigen::Index i = 0; i < N; ++i) {
    std::vector<Eigen::Index> J;
    for (Eigen::Index j = 0; j < N; ++j)
      if (j != i) J.push_back(j);
    Eigen::MatrixXd GJ(m, m);
    Eigen::VectorXd gi(m);
    for (Eigen::Index a = 0; a < m; ++a) {
      gi(a) = G(J[a], i);
      for (Eigen::Index b = 0; b < m; ++b) GJ(a, b) = G(J[a], J[b]);
    }
    Eigen::MatrixXd KJ = GJ;
    Eigen::VectorXd proj = gi;  // Y_J y
    double yy = G(i, i);        // |y|^2
    if (centred) {
      const Eigen::VectorXd r = GJ.rowwise().mean();  // X_J mu
      const double mu_x = gi.mean(), mu_mu = r.mean();
      KJ = GJ - r.replicate(1, m) - r.transpose().replicate(m, 1) + Eigen::MatrixXd::Constant(m, m, mu_mu);
      proj = gi - r - Eigen::VectorXd::Constant(m, mu_x) + Eigen::VectorXd::Constant(m, mu_mu);
      yy = G(i, i) - 2 * mu_x + mu_mu;
    }
    const SymmetricEigen e = symmetric_eigen_descending(KJ);
    double residual = yy;
    for (int k = 1; k <= kmax; ++k) {
      if (k <= kgen && e.values(k - 1) > 1e-12 * std::max(e.values(0), 1e-300)) {
        const double c = e.vectors.col(k - 1).dot(proj) / std::sqrt(e.values(k - 1));
        residual -= c * c;
      }
      gen[static_cast<std::size_t>(k - 1)].push_back(std::sqrt(std::max(residual, 0.0) / V));
    }
  }

  // Specificity: s = mu + sum_k b_k sigma_k u_k; training coefficients a_ik = sqrt(lambda_k) v_k[i].
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::MatrixXd B = [&] {
    Eigen::MatrixXd b(o.specificity_samples, kmax);
    for (Eigen::Index s = 0; s < b.rows(); ++s)
      for (int k = 0; k < kmax; ++k) b(s, k) = normal(rng);
    return b;
  }();
  std::vector<std::vector<double>> spec(static_cast<std::size_t>(kmax));
  const Eigen::VectorXd sigma = (full.values.head(kmax) / dof).cwiseSqrt();
  const Eigen::MatrixXd A = full.vectors.leftCols(kmax) * full.values.head(kmax).cwiseSqrt().asDiagonal();
  for (Eigen::Index s = 0; s < B.rows(); ++s) {
    Eigen::VectorXd dist2 = K.diagonal();  // |s - x_i|^2, accumulated component by component
    double ss = 0;
    for (int k = 0; k < kmax; ++k) {
      const double bk = B(s, k) * sigma(k);
      ss += bk * bk;
      dist2 -= 2 * bk * A.col(k);
      const double nearest = (dist2.array() + ss).minCoeff();
      spec[static_cast<std::size_t>(k)].push_back(std::sqrt(std::max(nearest, 0.0) / V));
    }
  }
  for (int k = 0; k < kmax; ++k) {
    double mean = 0, sd = 0;
    mean_sd(gen[static_cast<std::size_t>(k)], mean, sd);
    out.generalization_rmse_mm.push_back(mean);
    out.generalization_sd_mm.push_back(sd);
    mean_sd(spec[static_cast<std::size_t>(k)], mean, sd);
    out.specificity_rmse_mm.push_back(mean);
    out.specificity_sd_mm.push_back(sd);
  }
  return out;
}

}  // namespace sculptor::eval
