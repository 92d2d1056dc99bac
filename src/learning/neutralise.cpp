#include "sculptor/learning/neutralise.hpp"

#include <Eigen/Cholesky>

#include "sculptor/core/error.hpp"

namespace sculptor::learning {

void NeutraliseOptions::validate() const {
  SCULPTOR_CHECK(lambda_identity > 0 && lambda_expression > 0 && active_set_steps >= 1, InvalidArgument,
                 "NeutraliseOptions: lambda_identity {} and lambda_expression {} must be > 0, "
                 "active_set_steps {} >= 1",
                 lambda_identity, lambda_expression, active_set_steps);
}

Neutralised neutralise_face(const Eigen::VectorXd& x, const Pca& id, const Eigen::MatrixXd& E,
                            const NeutraliseOptions& o) {
  o.validate();
  const Eigen::Index D = x.size(), k = id.components.cols(), n = E.cols();
  SCULPTOR_CHECK(id.mean.size() == D && id.components.rows() == D && E.rows() == D, InvalidArgument,
                 "neutralise_face: scan has {} values, identity mean {}, components {} rows, E {} rows",
                 D, id.mean.size(), id.components.rows(), E.rows());
  SCULPTOR_CHECK(x.allFinite(), InvalidArgument, "neutralise_face: the scan has non-finite values");
  const double V = static_cast<double>(D / 3);
  // Unknowns z = (b, phi) with beta = sqrt(var) * b (whitened), A = [B diag(sqrt var), E].
  Eigen::MatrixXd A(D, k + n);
  for (Eigen::Index c = 0; c < k; ++c)
    A.col(c) = id.components.col(c) * std::sqrt(std::max(id.variance(c), 1e-12));
  A.rightCols(n) = E;
  const Eigen::VectorXd r = x - id.mean;
  // Energies per vertex (1/V), as the paper's E_vert; priors unnormalised.
  Eigen::MatrixXd H = A.transpose() * A / V;
  Eigen::VectorXd g = A.transpose() * r / V;
  H.diagonal().head(k).array() += o.lambda_identity;
  H.diagonal().tail(n).array() += o.lambda_expression;
  // Active set on phi in [0, 1]: fixed entries move to the right-hand side.
  std::vector<int> state(static_cast<size_t>(n), 0);  // 0 free, -1 at 0, +1 at 1
  Eigen::VectorXd z = Eigen::VectorXd::Zero(k + n);
  for (int step = 0; step < o.active_set_steps; ++step) {
    std::vector<Eigen::Index> free;
    Eigen::VectorXd fixed = Eigen::VectorXd::Zero(k + n);
    for (Eigen::Index i = 0; i < k; ++i) free.push_back(i);
    for (Eigen::Index e = 0; e < n; ++e) {
      if (state[static_cast<size_t>(e)] == 0) free.push_back(k + e);
      else fixed(k + e) = state[static_cast<size_t>(e)] > 0 ? 1.0 : 0.0;
    }
    const Eigen::VectorXd rhs = g - H * fixed;
    const auto m = static_cast<Eigen::Index>(free.size());
    Eigen::MatrixXd Hf(m, m);
    Eigen::VectorXd gf(m);
    for (Eigen::Index a = 0; a < m; ++a) {
      gf(a) = rhs(free[a]);
      for (Eigen::Index b = 0; b < m; ++b) Hf(a, b) = H(free[a], free[b]);
    }
    const Eigen::VectorXd zf = Hf.ldlt().solve(gf);
    z = fixed;
    for (Eigen::Index a = 0; a < m; ++a) z(free[a]) = zf(a);
    bool changed = false;
    for (Eigen::Index e = 0; e < n; ++e) {
      const double p = z(k + e);
      int& s = state[static_cast<size_t>(e)];
      if (s == 0 && (p < 0 || p > 1)) {
        s = p < 0 ? -1 : 1;
        changed = true;
      } else if (s != 0) {
        // Release a bound whose gradient pulls inward.
        const double grad = (H.row(k + e) * z)(0) - g(k + e);
        if ((s < 0 && grad < 0) || (s > 0 && grad > 0)) {
          s = 0;
          changed = true;
        }
      }
    }
    if (!changed) break;
  }
  for (Eigen::Index e = 0; e < n; ++e) z(k + e) = std::clamp(z(k + e), 0.0, 1.0);
  Neutralised out;
  out.beta = z.head(k);
  out.phi = z.tail(n);
  out.neutral = x - E * out.phi;
  out.residual_rms_mm = std::sqrt((A * z - r).squaredNorm() / V);
  SCULPTOR_CHECK(out.neutral.allFinite(), NumericalError, "neutralise_face: the solve gave non-finite values");
  return out;
}

}  // namespace sculptor::learning
