#pragma once
// Embedded deformation of a bone template onto a segmented scan (paper, "Registration on
// skull"; Sumner et al. 2007 deformation graph, regulariser as in DynamicFusion / FlyFusion).
//
//   auto opts = EmbeddedDeformationOptions::mandible();
//   RegistrationResult r = register_embedded_deformation(template_mandible, ct_mandible,
//                                                        landmarks, opts);
//
// Each vertex moves by the blend of its nearest nodes' affine maps,
//   v' = sum_j w_j(v) (A_j (v - g_j) + g_j + t_j),   w_j ~ exp(-|v - g_j|^2 / (2 sigma^2)),
// and the nodes minimise  E = E_d + lambda_l E_lmk + lambda_r E_reg  (eq. (2)) with
//   E_d   = lambda_d CD + (1 - lambda_d) CD_n                          (eq. (3))
//           CD: mean squared point distance, template->scan plus scan->template;
//           CD_n: the normal term, here the squared point-to-plane distance along the scan normal
//           (it vanishes when the surfaces are parallel; matches whose normals differ by more
//           than CorrespondenceOptions::max_normal_angle_deg are rejected outright, which is
//           what keeps the template off the inner side of thin bone);
//   E_lmk = sum over landmarks |L' - L|^2                              (eq. (4))
//   E_reg = sum over graph edges (j,k) both ways of
//             r_jk^2 |A_j (g_k - g_j) + g_j + t_j - (g_k + t_k)|^2
//           + rotation_weight sigma^2 sum_j |A_j^T A_j - I|^2 (off-diagonal and diagonal terms)
//           with r_jk the larger of the two nodes' regularisation weights (x50 on the orbits
//           and nose of a maxilla, supplied by the caller per template vertex).
// Nodes are sampled on the template's vertices by Poisson-disk sampling with radius sigma
// (greedy in vertex order: a vertex becomes a node when no node lies within sigma). Stages run
// coarse to fine; each stage starts from the previous result with fresh nodes. Every iteration
// re-finds the correspondences and takes one Levenberg-Marquardt step on the sparse normal
// equations: conjugate gradients preconditioned by a CHOLMOD supernodal Cholesky factor of the
// stage (pattern analysed once per stage, refactored when the preconditioner goes stale).
#include <Eigen/Core>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/flip_guard.hpp"
#include "sculptor/registration/result.hpp"

namespace sculptor::registration {

struct EmbeddedDeformationOptions {
  // Node interval per stage: "performed 4 times with node interval sigma ranging from 50 mm to
  // 2 mm" (paper, implementation details); the two middle values are ours (geometric-ish).
  std::vector<double> node_spacing_mm{50.0, 20.0, 8.0, 2.0};
  double lambda_d = 1.0;    // mandible default (paper): CD only
  double lambda_l = 0.01;   // mandible default (paper)
  double lambda_r = 0.001;  // mandible default (paper)
  double rotation_weight = 1.0;  // E_rot relative to the edge term (times sigma^2)
  int nodes_per_vertex = 4;      // nearest nodes blended per vertex
  int graph_neighbours = 6;      // nearest nodes each node is tied to by E_reg
  int iterations_per_stage = 12; // correspondence updates per stage (at most)
  double convergence_mm = 0.005; // a stage ends when no vertex moved more than this
  // Each step's normal equations are solved by conjugate gradients preconditioned with the
  // stage's last Cholesky factor; CHOLMOD refactors when that misses the tolerance.
  int pcg_iterations = 20;
  double pcg_tolerance = 1e-6;  // relative residual
  // Precondition with the coordinate-averaged 4 x 4-block system instead (factorised every
  // step; block_system.hpp), falling back to the full factor when CG misses the tolerance.
  bool separable_preconditioner = true;
  bool align_landmarks = true;   // rigid Procrustes on the landmarks before the first stage
  // Fold guard after every stage (flip_guard.hpp; not in the paper): smooths the displacement
  // where triangles flipped or collapsed against the aligned template, so no output folds.
  bool repair_folds = true;
  FlipRepairOptions fold_repair{};
  // The shape the fold guard measures against, in the template's frame and topology (empty: the
  // template itself). Set it to the original template when the template passed in is already
  // deformed (a shape-prior fit, shape_prior.hpp), so that no triangle ends up flipped against
  // the original.
  Eigen::MatrixX3d fold_reference{};
  CorrespondenceOptions correspondences{};
  int threads = 0;  // 0 = all available (OpenMP)

  static EmbeddedDeformationOptions mandible();  // lambda_d 1, lambda_l 0.01, lambda_r 0.001
  static EmbeddedDeformationOptions maxilla();   // lambda_d 0.5, lambda_l 0.005, lambda_r 0.0005
  // Not in the paper: 8 stages from 50 to 2 mm (50, 30, 20, 12, 8, 5, 3, 2) instead of 4. On the
  // virtual LUCY the 4-stage schedule leaves each stage short of its minimum (the 50 -> 20 and
  // 8 -> 2 mm jumps are too large): mandible 1.42 -> 0.88 mm on one far pair, 0.58 -> 0.52 mm
  // on the 40-run table; for the maxilla it was worse (0.51 -> 0.57 mm), so `sculptor
  // register` uses it for the mandible only (docs/registration.md). Same weights.
  static std::vector<double> refined_schedule();
  void validate() const;
};

// Per-vertex E_reg weights: `factor` within radius_mm of any row of centres, 1 elsewhere (the
// paper's x50 on the orbital and nasal regions of the maxilla, centred e.g. on orbitale and
// the nasal aperture's landmarks).
Eigen::VectorXd region_weights(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& centres,
                               double radius_mm, double factor = 50.0);

// regularisation_weights: one factor per template vertex (empty = all 1), e.g. 50 on the
// orbital and nasal regions of a maxilla. Throws InvalidArgument for invalid meshes (empty,
// non-finite, non-manifold), landmarks or options; NumericalError if the solve fails.
RegistrationResult register_embedded_deformation(const TriMesh& template_mesh,
                                                 const TriMesh& target,
                                                 const LandmarkPairs& landmarks,
                                                 const EmbeddedDeformationOptions& options = {},
                                                 const Eigen::VectorXd& regularisation_weights = {});

}  // namespace sculptor::registration
