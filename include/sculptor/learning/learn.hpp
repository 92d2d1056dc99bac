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
  // With jaw-open scans in the dataset, W and P are learned from them (pose_learning.hpp);
  // without, W stays the rule and P zero.
  bool learn_pose = true;
  PoseLearningOptions pose{};
  // An ICT-FaceKit folder (empty = none): its 53 expressions become E, transferred onto the
  // learned mean face (expression_basis.hpp), and face_only.count faces sampled from its
  // identity space, with skulls fitted by the first model, join the post-op scans in the shape
  // PCA (face_only.hpp; the role of FaceScape in the paper).
  std::filesystem::path ict_facekit;
  bool transfer_expressions = true;
  FaceOnlyOptions face_only{};
  void validate(const RegisteredDataset& data) const;
};

SculptorModel learn_model(const RegisteredDataset& data, const LearnOptions& options = {});

}  // namespace sculptor::learning
