#pragma once
// Fitting the model to scans that are NOT in its topology: one surface per part in any
// triangulation and frame (a CT pipeline's meshes, a surface scan, another model's output).
// Closest-point iterations around the paper's fitting energy (E_face + lambda_b E_beta +
// lambda_g E_gamma, lambda = 0.08), with both Chamfer halves as the data term:
//
//   min_{beta, gamma[, theta], T}  1/n sum_{v matched} d(M_v, T c_v)^2
//                                  + w_s/n_s sum_{s matched} d(T s, M)^2 + priors
//
// Each round: (1) every vertex of the fitted parts is matched to its closest point c_v on that
// part's scan (exact, TriangleBvh), and (a stride of) the scan's vertices to their closest points
// on the fitted surface; (2) a match is dropped when it is farther than max_distance_mm or than
// trim x the median, lands on an open boundary (the other mesh does not cover it) or the normals
// disagree by more than max_normal_angle_deg; (3) d is point-to-plane (plus tangential_weight of
// the tangential offset): a vertex may slide along the surface within a round, which point-to-
// point matching damps to a crawl; (4) one Gauss-Newton step: without pose (beta, gamma) and the
// rigid placement T (scan -> model) together, exact in (beta, gamma); with pose T by its own
// point-to-plane step, then (beta, gamma, theta) by PoseFitter with per-vertex weights, warm-
// started. A scan match is spread over its triangle's corners as targets with the exact term's
// gradient. Stops when both halves' RMS change by less than tolerance_mm.
//
// Closest points cannot see sliding along the surface: on the virtual LUCY the vertex error is
// about 1.6x that of a registered fit, and a free placement settles where the model fits the
// surface best, which for a small model is a degree or two off (docs/evaluation.md).
//
//   MeshFitOptions o;  o.pose = true;
//   MeshFitResult r = fit_to_surfaces(model, {{"face", scan.V, scan.F}}, {}, {}, o);
//   r.fit.params();  // shape, trait, jaw pose: `sculptor forward --params` form
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sculptor/io/landmarks_io.hpp"
#include "sculptor/model/fit.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor {

// One part's scan surface, in the scan's frame (mm).
struct ScanSurface {
  std::string part;  // the model part it shows: mandible, maxilla, face
  Eigen::MatrixX3d V;
  Eigen::MatrixX3i F;
};

struct MeshFitOptions {
  bool pose = false;   // also fit the jaw pose (PoseFitter); false: jaw closed (LinearFitter)
  bool rigid = true;   // re-estimate the scan's rigid placement T each round
  int max_rounds = 60;
  double tolerance_mm = 1e-4;     // stop when the RMS match distance changes by less
  double max_distance_mm = 10.0;  // matches farther than this are dropped
  double trim = 3.0;              // ... or farther than trim x the part's median (0: off)
  bool reject_boundary = true;    // drop matches on the scan's open boundary
  // ... or whose scan normal turns from the fitted vertex's normal by more than this (a match
  // on the other side of a thin plate, a crown's vertex on the bone beside it).
  double max_normal_angle_deg = 60.0;
  // Weight of the scan -> model half (scan vertices to the fitted surface; a scan region the
  // fit moved away from pulls it back) against the model -> scan half; 0: one-sided.
  double scan_to_model_weight = 1.0;
  // Weight of a match's offset along the scan's tangent plane against its offset along the
  // normal: 0 point-to-plane (fast: a vertex is not held back while it slides along the
  // surface), 1 point-to-point.
  double tangential_weight = 0.1;
  // Scan -> model frame before the first round (rotation, translation: x_model = R x + t), e.g.
  // from landmark_alignment(). Identity: the scan is already roughly in the model frame.
  Eigen::Matrix3d initial_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d initial_translation = Eigen::Vector3d::Zero();
  void validate() const;
};

struct MeshFitRound {
  double rms_mm = 0;       // RMS distance of the kept model -> scan matches, before this round's fit
  int matched = 0;         // kept model -> scan matches
  int dropped = 0;         // observed model vertices whose match was dropped
  double scan_rms_mm = 0;  // the same for the scan -> model half
  int scan_matched = 0;
};

struct MeshFitPart {
  std::string name;
  int vertices = 0, matched = 0;   // the part's model vertices, kept matches at the end
  double model_to_scan_rms_mm = 0;  // fitted vertices to the scan surface, kept matches
  double model_to_scan_max_mm = 0;
  double scan_to_model_rms_mm = 0;  // scan vertices to the fitted part's surface (every one)
  double scan_to_model_max_mm = 0;
};

struct MeshFitResult {
  PoseFitResult fit;  // parameters and the fitted head in the MODEL frame (jaw closed without pose)
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // scan -> model: x_model = R x + t
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  std::vector<MeshFitRound> rounds;
  std::vector<MeshFitPart> parts;  // one per scan surface, in the input's order
  bool converged = false;          // tolerance reached before max_rounds
};

// FitOptions.parts is ignored: the data term holds the parts of `scans` (each part at most once).
// Throws InvalidArgument for an unknown or repeated part, an empty or non-finite surface, or
// triangle indices out of range.
MeshFitResult fit_to_surfaces(const SculptorModel& model, const std::vector<ScanSurface>& scans,
                              const FitOptions& fit = {}, const PoseFitOptions& pose = {},
                              const MeshFitOptions& options = {});

// A rigid start for fit_to_surfaces: the scan's landmarks (scan frame) matched by name to the
// model's landmarks on its mean template (every group), procrustes (core/rigid.hpp) without
// scale. Returns the number of matched names; throws InvalidArgument with fewer than 3 or with
// collinear ones (the rotation about their line is undetermined).
int landmark_alignment(const SculptorModel& model, const io::LandmarkSet& scan_landmarks,
                       Eigen::Matrix3d& rotation, Eigen::Vector3d& translation);

}  // namespace sculptor
