#pragma once
// Skinning weights W and pose correctives P learned jointly with every scan's own shape beta,
// trait gamma and jaw pose theta (paper, "Learning on FaceScape", eq. E_F), for posed scans
// whose personal template is not known:
//   E_F = E_vert + lambda_col E_col + lambda_beta E_beta + lambda_gamma E_gamma
//         + lambda_W |W - W~|^2 + lambda_P |P|_F^2
//   E_vert  = 1/S sum_s 1/n sum_{v observed} |M_v(beta_s, gamma_s, theta_s; W, P) - y_sv|^2
//   E_col   = 1/S sum_s 1/n sum_{face v} max(0, m - s_v)^2
//             (s_v the signed distance of the posed face vertex to the posed skull, mandible +
//             maxilla: minus the distance to its closest skull point where the vertex is inside
//             the closed skull meshes, by an exact inside test (ray-cast winding number,
//             core/triangle_bvh.hpp, at every evaluation), plus it outside; with the default
//             margin m = 0 only vertices inside the bone are penalised, by their depth squared,
//             the gradient along the direction to the closest skull point)
//   E_beta  = 1/S sum_s |beta_s|^2 (whitened, as the model's coefficients), E_gamma alike,
//   |W - W~|^2 and |P|_F^2 over the face rows, divided by n (the observed vertex count) so
//   that every face vertex sees the same balance as in pose_learning.hpp.
// theta_s is the jaw rotation (axis-angle) and translation; the root stays at identity (the
// scans are registered in the model frame). Skull rows of W and P are fixed (mandible -> jaw,
// maxilla -> root). Minimised by L-BFGS-B (LBFGS++, w in [0, 1]) on Jacobi-scaled variables,
// in rounds: round 1 fits only the per-scan parameters (W, P fixed: the warm start, and the
// whole job when optimise_pose_space = false, i.e. fitting with pose); where the mandible is
// observed, W and P are then set per vertex given round 1's templates and poses
// (pose_learning.hpp, E_F without E_col) as a warm start; every later round optimises all of
// them jointly. The face vertices E_col tests (those within collision_search_mm of the skull)
// are found again before each round.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sculptor/learning/dataset.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor::learning {

struct JointPoseOptions {
  std::vector<std::string> data_parts;  // parts in E_vert; empty = every part. Must hold "face".
  double lambda_collision = 50.0;  // lambda_col (paper)
  double lambda_shape = 0.1;       // lambda_beta (paper)
  double lambda_trait = 0.1;       // lambda_gamma (paper)
  // lambda_W and lambda_P per face vertex, as in PoseLearningOptions (measured there; the
  // paper's 0.2 and 2.0 belong to its own, unstated normalisation).
  double lambda_weights = 1.0;
  double lambda_correctives = 1e-4;
  double collision_margin_mm = 0.0;  // m: a face vertex must lie at least this far outside
  double collision_search_mm =
      10.0;                         // face vertices farther than this from the skull are not tested
  bool optimise_pose_space = true;  // false: W and P fixed, only beta, gamma, theta per scan
  int max_rounds = 4;
  int lbfgs_iterations = 100;  // per round
  int lbfgs_memory = 10;
  double tolerance = 1e-4;  // stop when a round lowers the energy by less than this fraction
  void validate() const;
};

struct EnergyTerms {
  double vert = 0, collision = 0, shape = 0, trait = 0, weights = 0, correctives = 0;
  double total() const { return vert + collision + shape + trait + weights + correctives; }
};

struct ScanPoseFit {
  Eigen::VectorXd shape, trait;  // beta_s, gamma_s
  Eigen::Vector3d jaw_rot = Eigen::Vector3d::Zero(),
                  jaw_trans = Eigen::Vector3d::Zero();  // rad, mm
  Eigen::VectorXd template_vertices;  // 3V: T + S beta + D gamma (the recovered personal template)
  Eigen::VectorXd posed_vertices;     // 3V: the model's posed scan
};

struct JointPoseReport {
  int scans = 0;
  std::vector<EnergyTerms> energy;  // per round, [0] at the start (terms weighted by their lambda)
  std::vector<int> lbfgs_iterations;  // per round ([0] = 0)
  std::vector<double> face_rms_mm;    // RMS face error of the posed fits, per round
  std::vector<int> penetrating;  // face vertices inside the skull, summed over scans, per round
  std::vector<double> max_penetration_mm;
  std::vector<ScanPoseFit> fits;  // per scan, at the end
};

// scans: joint vertex arrays (3V, the model's order). With optimise_pose_space the model's face
// rows of W and P are replaced and posedirs_learned set; W~ is the model's W at the call.
JointPoseReport learn_pose_jointly(SculptorModel& model, const std::vector<Eigen::VectorXd>& scans,
                                   const JointPoseOptions& options = {});
// The dataset's jaw-open scans, their neutral post-op scans not used.
JointPoseReport learn_pose_jointly(SculptorModel& model, const RegisteredDataset& data,
                                   const JointPoseOptions& options = {});

// Inverse of the model's jaw pose for one scan: the template X with
// LBS(W, J(X), X + P f(theta)) = posed (the root at identity), J from the posed condyles
// (exact when the joint's vertices have no correctives, as in learned models: P acts on the face).
Eigen::VectorXd unpose_scan(const SculptorModel& model, const Eigen::VectorXd& posed,
                            const Eigen::Vector3d& jaw_rot, const Eigen::Vector3d& jaw_trans);

struct Penetration {
  int count = 0;                     // face vertices inside the skull
  double max_depth_mm = 0;           // deepest of them
  double sum_squared_depth_mm2 = 0;  // what E_col penalises
};
// Face vertices of `vertices` (3V, the model's parts) inside the skull (mandible + maxilla, closed
// meshes; exact inside test), among those within search_mm of it; depth = distance to the
// closest skull point.
Penetration face_penetration(const SculptorModel& model, const Eigen::VectorXd& vertices,
                             double search_mm = 10.0);

}  // namespace sculptor::learning
