#pragma once
// Model-prior stage (not in the paper's registration; the paper registers its learned model's
// mean template): before the non-rigid stages, fit a linear shape space in the template's own
// topology to the scan by closest-point iterations, so that the template starts near the right
// correspondence. On smooth regions (cheeks, forehead) the surface terms cannot tell where a
// vertex belongs along the surface and the non-rigid stages slide; a shape space fitted to the
// whole surface and the landmarks moves those regions the way the shapes it was learned from do.
//
//   X(c) = T (mean + B c),  T rigid (landmark Procrustes, optionally re-estimated),
//   E(c) = lambda_d CD + (1 - lambda_d) CD_n + lambda_l E_lmk + lambda_shape |c|^2
// with CD / CD_n the two Chamfer halves as in the non-rigid registrations (mean over matches),
// E_lmk the summed squared landmark residuals and c in units of each component's standard
// deviation. Linear least squares in c per correspondence update (K x K dense solve).
//
//   auto prior = build_shape_prior(training_meshes, 60);  // training shapes NOT the test scans
//   auto fit = fit_shape_prior(template_mesh, prior, scan, landmarks);
//   auto r = register_laplacian(fit.mesh, scan, landmarks, options);  // same landmark locations
#include <Eigen/Core>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/flip_guard.hpp"
#include "sculptor/registration/result.hpp"

namespace sculptor::registration {

struct ShapePrior {
  Eigen::VectorXd mean;   // 3N, vertex-major (x0 y0 z0 x1 ...), template frame, mm
  Eigen::MatrixXd basis;  // 3N x K, each column scaled by its component's standard deviation
  int vertices() const { return static_cast<int>(mean.size() / 3); }
  int components() const { return static_cast<int>(basis.cols()); }
  // Throws InvalidArgument when the sizes do not match a template of num_vertices vertices.
  void validate(int num_vertices) const;
};

// PCA of shapes in one topology (each N x 3, same vertex order, same frame as the template):
// the leading components that keep `variance_kept` of the variance, at most max_components.
// Throws InvalidArgument for fewer than 2 shapes or mismatched sizes.
ShapePrior build_shape_prior(const std::vector<Eigen::MatrixX3d>& shapes, int max_components,
                             double variance_kept = 0.9999);

struct ShapePriorFitOptions {
  int iterations = 15;           // correspondence updates
  double lambda_d = 0.5;         // point vs point-to-plane mix, as the registrations
  double lambda_l = 0.03;        // landmark weight (sum of squared residuals)
  double lambda_shape = 1e-3;    // Tikhonov weight on the coefficients (std units)
  bool align_landmarks = true;   // start from the landmark Procrustes of the mean
  bool refine_alignment = true;  // re-estimate the rigid T after each coefficient solve
  double convergence_mm = 0.01;
  // Fold guard on the fitted shape against the template (a linear combination of shapes can
  // flip a sliver triangle); flip_guard.hpp.
  bool repair_folds = true;
  FlipRepairOptions fold_repair{};
  CorrespondenceOptions correspondences{};
  int threads = 0;
  void validate() const;
};

struct ShapePriorFit {
  // mean + B c in the TEMPLATE's frame and topology (a new template for the non-rigid stages;
  // the landmark locations of the template stay valid).
  TriMesh mesh;
  Eigen::VectorXd coefficients;
  SimilarityTransform alignment;  // template frame -> scan
  int iterations = 0;
  int folds_repaired = 0;
  double mean_distance_mm = 0;  // template -> scan over the accepted matches, last update
  double seconds = 0;
};

// Node spacings (mm) for the embedded-deformation stages after a shape-prior fit: the fit has
// done the coarse work and coarse stages after it only let the template slide (measured on the
// virtual LUCY, docs/registration.md): mandible 5, 2 mm; maxilla 5 mm (finer maxilla stages fold
// its sliver triangles and the fold guard's repairs cost accuracy). Start them from the fit in
// the scan frame (align_landmarks = false), with fold_reference = the aligned original template
// and the fit's own fold repair off (the stages' guard repairs against the original).
std::vector<double> bone_schedule_after_prior(bool maxilla);

ShapePriorFit fit_shape_prior(const TriMesh& template_mesh, const ShapePrior& prior,
                              const TriMesh& target, const LandmarkPairs& landmarks,
                              const ShapePriorFitOptions& options = {});

}  // namespace sculptor::registration
