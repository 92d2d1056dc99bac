#pragma once
// Laplacian-regularised non-rigid registration of the face template onto a face scan (paper,
// "Registration on face"):  E = E_d + lambda_l E_lmk + lambda_lap E_lap  (eq. (5)), with E_d and
// E_lmk as for the bones (eqs. (3), (4)) and
//   E_lap = 1/N sum_i |(L (X - X_0))_i|^2,
// L the uniform Laplacian of the template, X_0 the template after landmark Procrustes. The
// Laplacian acts on the displacement, so the template keeps its own detail and topology while
// the scan's noise is smoothed away (the paper follows FLAME for this term; FLAME's registration
// regularises the displacement from its model the same way). Each iteration re-finds the
// correspondences with robust rejection (distance, normal angle, scan boundary = holes, template
// boundary = where the scan goes on into hair, ears and neck) and solves the sparse quadratic
// with CHOLMOD (pattern analysed once; as for the bones, a stale factor preconditions CG).
#include <Eigen/Core>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/flip_guard.hpp"
#include "sculptor/registration/result.hpp"

namespace sculptor::registration {

struct LaplacianRegistrationOptions {
  double lambda_d = 0.5;    // paper: face lambda_d
  double lambda_l = 0.03;   // paper: face lambda_l
  double lambda_lap = 10.0; // paper: face lambda_lap
  // The Laplacian weight per stage as multiples of lambda_lap, stiff to the paper's value (ours:
  // a stiff start lets the landmarks and the coarse shape lead before the details are fitted).
  std::vector<double> stiffness_schedule{100.0, 10.0, 1.0};
  // Optional coarse embedded-deformation stages (node spacing, mm) before the Laplacian ones:
  // not in the paper; empty by default.
  std::vector<double> embedded_spacing_mm{};
  double embedded_lambda_l = -1;  // their landmark weight (< 0: lambda_l)
  int embedded_iterations = -1;   // their correspondence updates per stage (< 1: the ED default, 12)
  int iterations_per_stage = 10;
  double convergence_mm = 0.005;
  bool align_landmarks = true;
  // Fold guard after every stage (flip_guard.hpp; not in the paper): smooths the displacement
  // where triangles flipped or collapsed against the aligned template, so no output folds.
  bool repair_folds = true;
  FlipRepairOptions fold_repair{};
  // As EmbeddedDeformationOptions::fold_reference (empty: the template itself).
  Eigen::MatrixX3d fold_reference{};
  CorrespondenceOptions correspondences{};
  // Precondition each step's conjugate gradients with the coordinate-averaged system (one
  // third of the unknowns, factorised every step; block_system.hpp) instead of a stale
  // Cholesky factor of the full system (false: the previous solver). Same tolerance either way.
  bool separable_preconditioner = true;
  int threads = 0;
  void validate() const;
  // Not in the paper: embedded-deformation stages (50, 20, 8 mm, landmark weight 0.3) before the
  // Laplacian ones, which alone stall in a local minimum for faces far from the template, and a
  // last Laplacian stage at lambda_lap 1 that fits the surface to < 0.1 mm (docs/registration.md,
  // "refined" rows). The paper's weights in its own stages. (Rim-to-rim matches, for scans cut where the
  // template ends, are CorrespondenceOptions::match_boundaries.)
  static LaplacianRegistrationOptions refined();
  // After a shape-prior fit (shape_prior.hpp): the refined stages with 5 correspondence updates
  // per stage instead of 10 (the fit has done the coarse work: on far LUCY subjects 0.01 mm
  // worse, half the time; docs/registration.md). Start them from the fit in the scan frame
  // (align_landmarks = false) with fold_reference = the aligned original template.
  static LaplacianRegistrationOptions after_prior();
};

RegistrationResult register_laplacian(const TriMesh& template_mesh, const TriMesh& target,
                                      const LandmarkPairs& landmarks,
                                      const LaplacianRegistrationOptions& options = {});

}  // namespace sculptor::registration
