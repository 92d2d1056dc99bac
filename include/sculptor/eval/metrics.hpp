#pragma once
// Distances between meshes for model evaluation (paper, "Model Evaluation"): per-vertex errors
// where two vertex arrays are in correspondence, Chamfer and Hausdorff distances where not.
#include <Eigen/Core>
#include <vector>

namespace sculptor::eval {

// Per-vertex Euclidean distances |a_v - b_v| of two flattened (xyz-interleaved) vertex arrays.
Eigen::VectorXd vertex_distances(const Eigen::VectorXd& a, const Eigen::VectorXd& b);

struct ErrorStats {
  double mean_mm = 0;  // mean per-vertex distance (what the paper's tables call MSE, in mm)
  double rmse_mm = 0;  // root of the mean squared per-vertex distance
  double max_mm = 0;
};
ErrorStats error_stats(const Eigen::VectorXd& distances);

// Between two point sets (mesh vertices), nearest neighbours by a kd-tree (nanoflann):
// Chamfer = mean of the two directed mean nearest distances, Hausdorff = the larger directed
// maximum. Vertex-to-vertex, so both slightly overestimate surface distances on coarse meshes.
struct SurfaceDistance {
  double chamfer_mm = 0;
  double hausdorff_mm = 0;
};
SurfaceDistance surface_distance(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b);

// Mean and the half-width of its 95 % confidence interval (Student t, n - 1 degrees of freedom).
struct MeanCi {
  double mean = 0;
  double half_width = 0;  // 0 for fewer than two values
  int n = 0;
};
MeanCi mean_ci95(const std::vector<double>& values);

double pearson_correlation(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace sculptor::eval
