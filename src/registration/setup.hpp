#pragma once
// Private: steps every template-to-scan registration shares.
#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/procrustes.hpp"
#include "sculptor/registration/result.hpp"

namespace sculptor::registration::detail {

// Rigid Procrustes of the template's landmarks onto the scan's (identity when disabled or
// fewer than 3 landmarks).
SimilarityTransform landmark_alignment(const TriMesh& template_mesh, const LandmarkPairs& landmarks,
                                       bool enabled);

// The deformed template's vertices into the result (template normals dropped: they no longer
// match) and the total time.
void finish_result(RegistrationResult& result, const Eigen::MatrixX3d& V, double seconds);

}  // namespace sculptor::registration::detail
