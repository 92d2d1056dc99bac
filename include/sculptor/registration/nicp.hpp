#pragma once
// Baseline: optimal-step non-rigid ICP (Amberg, Romdhani & Vetter, CVPR 2007). Every template
// vertex carries an affine map X_i (4 x 3); for a stiffness alpha the energy
//   alpha sum_edges |(X_i - X_j)^T G|^2 + sum_i w_i |X_i^T [v_i;1] - u_i|^2
//   + beta sum_landmarks |X^T [v;1] - l|^2,      G = diag(1, 1, 1, gamma),
// is minimised exactly for fixed closest points u_i (w_i = 0 for rejected matches), the closest
// points are re-found, and so on until X settles; then alpha steps down the schedule.
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/result.hpp"

namespace sculptor::registration {

struct NicpOptions {
  // Stiffness per stage; Amberg et al. step alpha down from large to small. Ours, for mm and
  // template edges of 1-3 mm.
  std::vector<double> stiffness_schedule{10000.0, 5000.0, 2000.0, 1000.0, 500.0, 200.0, 100.0};
  double gamma = 1.0;           // weight of the translation part (Amberg et al.: 1)
  double landmark_weight = 1.0; // beta, scaled down with alpha as alpha / alpha_0
  int max_iterations_per_stage = 10;
  double convergence_mm = 0.01;
  bool align_landmarks = true;
  CorrespondenceOptions correspondences{};  // target_to_template is not used
  int threads = 0;
  void validate() const;
};

RegistrationResult register_nicp(const TriMesh& template_mesh, const TriMesh& target,
                                 const LandmarkPairs& landmarks, const NicpOptions& options = {});

}  // namespace sculptor::registration
