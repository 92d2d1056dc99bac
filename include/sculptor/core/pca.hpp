#pragma once
// Principal component analysis, the one used everywhere: the shape, trait, identity and
// appearance spaces (learning), the registration shape prior, and the evaluation curves.
//
//   const sculptor::Pca p = sculptor::pca(samples, 10, /*centred=*/true);  // samples N x D
//   Eigen::VectorXd x = p.mean + p.components * coeffs;
#include <Eigen/Core>

namespace sculptor {

// Principal components of the rows of `samples` (N x D): components are unit columns
// (D x k), variances their sample variances; centred PCA subtracts the mean first, uncentred
// PCA (for offsets such as d_i, where zero means "no change") does not. Solved on the N x N
// Gram matrix (N samples, D = 3V coordinates of ~10^5); a component of zero variance is a zero
// column.
struct Pca {
  Eigen::VectorXd mean;         // D (zeros when uncentred)
  Eigen::MatrixXd components;   // D x k, orthonormal columns
  Eigen::VectorXd variance;     // k, descending
  double total_variance = 0.0;  // sum over all components
};
// Throws InvalidArgument unless 1 <= k <= N - 1 (centred) or N (uncentred), or for NaN/Inf.
Pca pca(const Eigen::MatrixXd& samples, int k, bool centred);

// Eigenpairs of a symmetric positive semi-definite matrix (a Gram or covariance matrix),
// eigenvalues descending, negative round-off clamped to zero. Throws NumericalError when the
// solver fails.
struct SymmetricEigen {
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;  // column c belongs to values(c)
};
SymmetricEigen symmetric_eigen_descending(const Eigen::MatrixXd& K);

}  // namespace sculptor
