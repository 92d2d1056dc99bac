#pragma once
// Parameter learning from registered pre/post data (paper, "Parameter Learning"):
// T and S by PCA of the post-operative scans, D by PCA of the surgery offsets
// d_i = T_post^i - T_pre^i (uncentred: zero means "no change"). The SCULPTOR-SIMPLE ablation
// (paper, "Model Evaluation") instead puts every pre- and post-operative scan into one shape
// space and has no trait space. W starts as a rule (mandible -> jaw, maxilla -> root, face
// blended by the distance to the two bones); W and P are then learned from the dataset's
// jaw-open scans where it has any (pose_learning.hpp), else P is zero and the model file says
// posedirs_learned = false.
#include <filesystem>
#include <vector>

#include "sculptor/learning/dataset.hpp"
#include "sculptor/learning/face_only.hpp"
#include "sculptor/learning/joint_pose_learning.hpp"
#include "sculptor/learning/pose_learning.hpp"
#include "sculptor/model/model.hpp"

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

enum class PoseMethod { KnownTemplates, Joint };

enum class ModelVariant {
  Sculptor,  // shape from post-op scans + trait from post - pre
  Simple,    // SCULPTOR-SIMPLE: shape from all pre- and post-op scans, no trait
};

struct LearnOptions {
  ModelVariant variant = ModelVariant::Sculptor;
  // The official release keeps 50 shape and 10 trait components; -1 = as many as the data
  // gives (subjects - 1 shape, subjects trait; SIMPLE: 2 * subjects - 1 shape).
  int num_shape = 50;
  int num_trait = 10;
  std::string name = "sculptor-learned";
  // With jaw-open scans in the dataset, W and P are learned from them; without, W stays the
  // rule and P zero. KnownTemplates: each scan's template is its subject's post-op scan
  // (pose_learning.hpp, per-vertex Levenberg-Marquardt). Joint: the paper's E_F, templates
  // unknown, per-scan beta, gamma, theta optimised with W and P (joint_pose_learning.hpp).
  bool learn_pose = true;
  PoseMethod pose_method = PoseMethod::KnownTemplates;
  PoseLearningOptions pose{};
  JointPoseOptions joint_pose{};
  // Alternation of the LUCY stage and the pose stage (paper, "Optimization Summary"). LUCY
  // stage: every pre- and post-op scan is fitted by the current model with a jaw pose
  // (beta, gamma, theta; W and P fixed), the pose is taken out of the scan (unpose_scan) and
  // T, S, D are learned again from the unposed templates; then W and P again. Stops when the
  // total energy (E_L + E_F, LearnIteration) decreases by less than alternation_tolerance
  // (relative); a last iteration that raised it is discarded. 1 = one pass, no LUCY fit.
  int max_alternations = 1;
  double alternation_tolerance = 1e-3;
  int lucy_fit_stride = 4;  // the LUCY stage's fit uses every 4th vertex (JointPoseOptions.data_stride)
  // An ICT-FaceKit folder (empty = none): its 53 expressions become E, transferred onto the
  // learned mean face (expression_basis.hpp), and face_only.count faces sampled from its
  // identity space, with skulls fitted by the first model, join the post-op scans in the shape
  // PCA (face_only.hpp; the role of FaceScape in the paper).
  std::filesystem::path ict_facekit;
  bool transfer_expressions = true;
  FaceOnlyOptions face_only{};
  void validate(const RegisteredDataset& data) const;
};

// One iteration of the alternation. E_L: mean over the pre- and post-op scans of
// min over beta, gamma, theta of E_vert + lambda_beta |beta|^2 + lambda_gamma |gamma|^2 with the
// iteration's model (the LUCY stage's energy with T_p = the unposed scan: E_vert and E_lap
// vanish, what is left is how far the scans are from the model's shape space, E_sreg over
// every part); E_F: the pose stage's final energy.
struct LearnIteration {
  double lucy_energy = 0, pose_energy = 0;
  double total() const { return lucy_energy + pose_energy; }
  double mean_jaw_rot_deg = 0, max_jaw_rot_deg = 0;  // the minor poses the LUCY fit found
  std::vector<EnergyTerms> pose_rounds;               // E_F per round (joint method)
  std::vector<double> pose_energy_per_iteration;      // pose stage energies (known-template method)
};
struct LearnReport {
  std::vector<LearnIteration> iterations;
  int kept = 0;  // the iteration whose model was returned (0-based)
};

SculptorModel learn_model(const RegisteredDataset& data, const LearnOptions& options = {},
                          LearnReport* report = nullptr);

}  // namespace sculptor::learning
