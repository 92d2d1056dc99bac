#pragma once
// Forward evaluation of the model (paper eq. (2); official forward layer, DESIGN.md §2).
#include <Eigen/Core>
#include <vector>

#include "sculptor/model/model.hpp"

namespace sculptor {

// One set of model parameters. Coefficient vectors shorter than the model's component count are
// padded with zeros; longer ones are an error.
struct ModelParams {
  Eigen::VectorXf shape;                                 // beta
  Eigen::VectorXf trait;                                 // gamma
  Eigen::VectorXf expression;                            // phi
  Eigen::Vector3f global_rot = Eigen::Vector3f::Zero();  // axis-angle, rad, about the root joint
  Eigen::Vector3f jaw_rot = Eigen::Vector3f::Zero();     // axis-angle, rad, about the jaw joint
  Eigen::Vector3f jaw_trans = Eigen::Vector3f::Zero();   // mm, in the head frame
  Eigen::Vector3f transl = Eigen::Vector3f::Zero();      // mm, applied last
};

struct EvaluateOptions {
  int threads = 0;  // 0 = all available (OpenMP); results do not depend on the count
};

// Posed meshes of a batch: vertices [B, 3V] (row b = vertex-major xyz of subject b, the
// model's vertex order) and joints [B, 6] (root xyz, jaw xyz), posed, in mm.
struct ForwardBatch {
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> vertices;
  Eigen::Matrix<float, Eigen::Dynamic, 3 * kNumJoints, Eigen::RowMajor> joints;
  int batch_size() const { return static_cast<int>(vertices.rows()); }
};

// Precomputes what every evaluation shares (the joint regressor applied to the bases) so that
// a batch costs one pass over the basis bytes. Holds a reference: the model must outlive it.
class ModelEvaluator {
 public:
  explicit ModelEvaluator(const SculptorModel& model);
  // Evaluates a batch into `out` (resized only when its shape differs, so repeated calls
  // reuse the buffers). Throws InvalidArgument for over-long or non-finite parameters.
  void evaluate(const std::vector<ModelParams>& params, ForwardBatch& out,
                const EvaluateOptions& options = {}) const;
  const SculptorModel& model() const { return model_; }

 private:
  const SculptorModel& model_;
  bool has_pose_correctives_ = false;
  Eigen::Matrix<float, 3 * kNumJoints, 1> joint_template_;                // Jreg T
  Eigen::Matrix<float, 3 * kNumJoints, Eigen::Dynamic> joint_shapedirs_;  // Jreg S
  Eigen::Matrix<float, 3 * kNumJoints, Eigen::Dynamic> joint_traitdirs_;  // Jreg D
};

// Convenience: one set of parameters; returns [V,3] posed vertices (joints via the batch API).
VerticesF evaluate(const SculptorModel& model, const ModelParams& params);
ForwardBatch evaluate_batch(const SculptorModel& model, const std::vector<ModelParams>& params,
                            const EvaluateOptions& options = {});

// Unposed shape T + S beta + D gamma + E phi (no pose correctives, no skinning).
VerticesF shaped_template(const SculptorModel& model, const ModelParams& params);

}  // namespace sculptor
