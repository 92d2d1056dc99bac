#pragma once
// Principal component analysis of sample rows (implemented in learn.cpp); its own header so
// that neutralise.hpp and learn.hpp can both use it.
#include <Eigen/Core>

namespace sculptor::learning {

// Principal components of the rows of `samples` (N x D): components are unit columns
// (D x k), variances their sample variances; centred PCA subtracts the mean first, uncentred
// PCA (for offsets such as d_i, where zero means "no change") does not.
struct Pca {
  Eigen::VectorXd mean;         // D (zeros when uncentred)
  Eigen::MatrixXd components;   // D x k, orthonormal columns
  Eigen::VectorXd variance;     // k, descending
  double total_variance = 0.0;  // sum over all components
};
Pca pca(const Eigen::MatrixXd& samples, int k, bool centred);

}  // namespace sculptor::learning
