#pragma once
// The statistical-model curves of the paper's "Model Evaluation" (after Styner et al. 2003),
// for a PCA space learned from the rows of `samples` (N scans x 3V coordinates, mm):
//   compactness(k)    fraction of the training variance the first k components explain;
//   generalization(k) leave-one-out: RMS per-vertex error of reconstructing each held-out
//                     scan with k components learned from the others;
//   specificity(k)    RMS per-vertex distance of random model instances (coefficients ~ N(0,1)
//                     in units of the component's standard deviation) to the nearest training scan.
// All three are computed exactly from the N x N Gram matrix of the samples (no D x k basis is
// formed), so a 72-scan, 38k-vertex space takes well under a second.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace sculptor::eval {

struct CurveOptions {
  int max_components = -1;     // -1 = every component the data allows
  int specificity_samples = 1000;
  std::uint64_t seed = 0;
  void validate() const;
};

struct SpaceCurves {
  std::vector<int> components;                 // k = 1..K
  std::vector<double> compactness;             // cumulative explained fraction, 0..1
  std::vector<double> generalization_rmse_mm;  // mean over held-out scans
  std::vector<double> generalization_sd_mm;    // their standard deviation
  std::vector<double> specificity_rmse_mm;     // mean over random instances
  std::vector<double> specificity_sd_mm;
};

// centred = false for offset spaces (the trait space of d_i = post - pre), whose origin is
// "no change" rather than the mean.
SpaceCurves space_curves(const Eigen::MatrixXd& samples, bool centred, const CurveOptions& options = {});

}  // namespace sculptor::eval
