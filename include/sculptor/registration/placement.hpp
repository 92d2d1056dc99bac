#pragma once
// Rigid placement of a template on a scan without landmarks, for scans in any frame: the scan
// as given (already in the template's frame, perhaps with more or less around it: a head with
// its back for a face mask), the centroids matched, and the four proper rotations that map the
// template's principal axes onto the scan's; each candidate refined by trimmed point-to-plane
// ICP and scored by the template's mean distance to the scan (capped, and counted at the cap
// where the normals disagree by more than 90 degrees, so that a mirrored or inside-out fit
// scores badly). A later candidate replaces the best only when it scores below
// `prefer_earlier_within` x the best's score: ties go to the earlier (as given, centroids, axes).
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/icp.hpp"
#include "sculptor/registration/procrustes.hpp"

namespace sculptor::registration {

struct PlacementOptions {
  bool principal_axes = true;    // also try the principal-axes candidates
  double score_cap_mm = 10.0;    // a vertex farther than this (or facing away) counts this much
  double prefer_earlier_within = 0.95;
  bool two_sided = true;         // the score averages template -> scan and scan -> template
  int max_points = 1000;          // template vertices the candidates are refined and scored on (a stride)
  IcpOptions icp = {.max_iterations = 40, .trim_fraction = 0.7, .max_normal_angle_deg = 60.0, .convergence_mm = 1e-3};
  int threads = 0;
  void validate() const;
};

struct Placement {
  SimilarityTransform transform;  // template -> scan
  std::string chosen;             // "as given", "centroids" or "principal axes k" (k = 1..4)
  double score_mm = 0;            // of the chosen candidate
  std::vector<double> candidate_scores_mm;  // in the order above
  std::vector<std::string> candidate_names;
  std::vector<SimilarityTransform> candidates;  // each after its ICP
};

Placement place_rigidly(const TriMesh& template_mesh, const TriMesh& scan, const PlacementOptions& o = {});

}  // namespace sculptor::registration
