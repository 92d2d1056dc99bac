#include "sculptor/core/pca.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor {

SymmetricEigen symmetric_eigen_descending(const Eigen::MatrixXd& K) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(K);
  SCULPTOR_CHECK(eig.info() == Eigen::Success, NumericalError,
                 "eigen-decomposition of a {} x {} symmetric matrix failed", K.rows(), K.cols());
  SymmetricEigen out;
  out.values = eig.eigenvalues().reverse().cwiseMax(0.0);
  out.vectors = eig.eigenvectors().rowwise().reverse();
  return out;
}

Pca pca(const Eigen::MatrixXd& X, int k, bool centred) {
  const Eigen::Index N = X.rows();
  SCULPTOR_CHECK(N >= 2 && k >= 1 && k <= (centred ? N - 1 : N), InvalidArgument,
                 "pca: {} samples cannot give {} {} components", N, k,
                 centred ? "centred" : "uncentred");
  SCULPTOR_CHECK(X.allFinite(), InvalidArgument, "pca: the samples contain NaN or Inf");
  Pca out;
  out.mean =
      centred ? Eigen::VectorXd(X.colwise().mean().transpose()) : Eigen::VectorXd::Zero(X.cols());
  const Eigen::MatrixXd Y = X.rowwise() - out.mean.transpose();
  // Gram matrix trick: N x N eigenproblem instead of D x D.
  const SymmetricEigen eig = symmetric_eigen_descending(Y * Y.transpose());
  const double dof = centred ? static_cast<double>(N - 1) : static_cast<double>(N);
  out.total_variance = eig.values.sum() / dof;
  out.components.resize(X.cols(), k);
  out.variance.resize(k);
  for (int c = 0; c < k; ++c) {
    const double lambda = eig.values(c);
    out.variance(c) = lambda / dof;
    out.components.col(c) =
        lambda > 0 ? Eigen::VectorXd(Y.transpose() * eig.vectors.col(c) / std::sqrt(lambda))
                   : Eigen::VectorXd::Zero(X.cols());
  }
  return out;
}

}  // namespace sculptor
