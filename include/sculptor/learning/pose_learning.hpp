#pragma once
// Skinning weights W and pose correctives P from jaw-open scans (paper, "Parameter Learning",
// eq. E_F). Each jaw-open scan y_s has a neutral counterpart x (the same subject's post-op scan:
// its personal template T_p, known exactly in registered data). Per scan the jaw pose
// (R_s, t_s) is the rigid motion of the mandible (mandible_jaw_pose, model/lbs.hpp: exact, the
// mandible is rigid); then, for every face vertex v, with the model's LBS (lbs.hpp)
//   E_v(w_v, P_v) = 1/S sum_s |x'_sv - y_sv|^2 + lambda_W (w_v - w~_v)^2 + lambda_P |P_v|_F^2,
//   x'_sv = (1 - w_v) (x_v + P_v f_s) + w_v (R_s (x_v + P_v f_s - J_s) + J_s + t_s),
//   f_s = vec(R_s - I) (row-major, the model's pose feature),
// is minimised per vertex by Levenberg-Marquardt on its 28 unknowns (x' is bilinear in w_v and
// P_v; w_v stays in [0, 1]); a step is kept only where it lowers that vertex's energy, so the
// total never increases. Given the poses the vertices are independent, so 28-unknown
// Gauss-Newton solves replace the paper's joint L-BFGS and converge in a few iterations. The collision term
// E_col and per-scan beta/gamma are not needed here (the personal templates are known); for scans
// whose templates are unknown see joint_pose_learning.hpp (the paper's E_F, which also uses this
// solver as its warm start).
#include <Eigen/Core>
#include <vector>

#include "sculptor/learning/dataset.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor::learning {

struct PoseLearningOptions {
  int max_iterations = 30;
  double lambda_weights = 1.0;      // lambda_W: pull toward the initial rule weights (mm^2 per unit)
  // lambda_P: ridge on the correctives. Small, because the pose features (R - I) are small
  // (|R - I| ~ 0.1-0.4 for 5-25 degrees), so a corrective of a few mm needs P entries of tens
  // of mm; it only fixes the directions the scans' poses do not excite.
  double lambda_correctives = 1e-4;
  double tolerance = 1e-6;          // stop when the energy decreases by less than this fraction
  void validate() const;
};

struct PoseLearningReport {
  int scans = 0;
  std::vector<double> energy;          // per iteration (0 = the initial W, P = 0)
  std::vector<double> face_rms_mm;     // RMS face-vertex error of the posed scans, per iteration
  std::vector<Eigen::Vector3d> jaw_rot, jaw_trans;  // per scan: axis-angle (rad), mm
};

// Updates model.lbs_weights (face rows) and model.posedirs (face rows) and sets
// posedirs_learned; the model must have the dataset's topology. Throws InvalidArgument without
// jaw-open scans.
PoseLearningReport learn_skinning_and_correctives(SculptorModel& model, const RegisteredDataset& data,
                                                  const PoseLearningOptions& options = {});
// The same with each scan's template given (3V each, the model's order); the jaw joint from the
// model's regressor.
PoseLearningReport learn_skinning_and_correctives(SculptorModel& model, const std::vector<Eigen::VectorXd>& templates,
                                                  const std::vector<Eigen::VectorXd>& scans,
                                                  const PoseLearningOptions& options = {});

}  // namespace sculptor::learning
