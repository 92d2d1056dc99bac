#pragma once
// Metrics for model evaluation (paper, "Model Evaluation"): per-vertex errors where two vertex
// arrays are in correspondence, confidence intervals and correlations. Their summary
// (DistanceStats) and the Chamfer / Hausdorff distances where there is no correspondence are
// core's (core/surface_distance.hpp).
#include <Eigen/Core>
#include <vector>

#include "sculptor/core/surface_distance.hpp"

namespace sculptor::eval {

// Per-vertex Euclidean distances |a_v - b_v| of two flattened (xyz-interleaved) vertex arrays.
Eigen::VectorXd vertex_distances(const Eigen::VectorXd& a, const Eigen::VectorXd& b);

// Mean and the half-width of its 95 % confidence interval (Student t, n - 1 degrees of freedom).
struct MeanCi {
  double mean = 0;
  double half_width = 0;  // 0 for fewer than two values
  int n = 0;
};
MeanCi mean_ci95(const std::vector<double>& values);

double pearson_correlation(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace sculptor::eval
