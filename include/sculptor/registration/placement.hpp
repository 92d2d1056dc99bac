#pragma once
// Rigid placement of a template on a scan without landmarks, for scans in any frame: the
// centroids matched (a scan roughly in the template's frame), and the four proper rotations that
// map the template's principal axes onto the scan's; each candidate refined by trimmed
// point-to-plane ICP and scored by the template's mean distance to the scan (capped, and counted
// at the cap where the normals disagree by more than 90 degrees, so that a mirrored or inside-out
// fit scores badly). The best candidate is kept; the centroids' one wins ties within
// `prefer_centroids_within`.
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/icp.hpp"
#include "sculptor/registration/procrustes.hpp"

namespace sculptor::registration {

struct PlacementOptions {
  bool principal_axes = true;    // also try the principal-axes candidates
  double score_cap_mm = 10.0;    // a vertex farther than this (or facing away) counts this much
  double prefer_centroids_within = 0.9;  // a principal-axes candidate must score below this x the centroids' one
  IcpOptions icp = {.max_iterations = 50, .trim_fraction = 0.7, .max_normal_angle_deg = 60.0};
  int threads = 0;
  void validate() const;
};

struct Placement {
  SimilarityTransform transform;  // template -> scan
  std::string chosen;             // "centroids" or "principal axes k" (k = 1..4)
  double score_mm = 0;            // of the chosen candidate
  std::vector<double> candidate_scores_mm;  // centroids first
};

Placement place_rigidly(const TriMesh& template_mesh, const TriMesh& scan, const PlacementOptions& o = {});

// The placement score of template vertices V (already moved) with normals N against the scan.
double placement_score(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& N, const TriMesh& scan,
                       double cap_mm, int threads = 0);

}  // namespace sculptor::registration
