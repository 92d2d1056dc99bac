#pragma once
// Face-only subjects (the role FaceScape plays in the paper, "Parameter Learning": faces
// without CT whose skulls are fitted by the model): faces sampled from ICT-FaceKit's identity
// space, transferred onto the model's mean face (expression_basis.hpp), each with the skull the
// model predicts for it (a face-only fit of shape and trait, lambda 0.08, model/fit.hpp). Added
// to the post-op scans they widen the face part of the shape space beyond the LUCY-like data.
#include <Eigen/Core>
#include <cstdint>

#include "sculptor/learning/expression_basis.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor::learning {

struct FaceOnlyOptions {
  int count = 0;
  std::uint64_t seed = 1;
  double identity_sd = 1.0;  // ICT identity weights ~ N(0, sd^2) (ICT's modes are 1 sd)
  void validate() const;
};

// Rows: joint vertex arrays (3V, the model's order): the sampled face and the fitted skull.
// `identity`: ICT's identity modes transferred onto the model's mean face (transfer_identity).
Eigen::MatrixXd face_only_subjects(const SculptorModel& model, const ExpressionBasis& identity,
                                   const FaceOnlyOptions& options);

// The model's mean face as a mesh and its 68 iBUG vertex ids (part-local), for the transfers.
TriMesh mean_face(const SculptorModel& model, Eigen::VectorXi* ibug68);

}  // namespace sculptor::learning
