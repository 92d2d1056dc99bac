#pragma once
// Closest-point correspondences in both directions (the two halves of the Chamfer distance,
// paper eq. (3)) with the robust rejection the non-rigid registrations share: a distance limit,
// a normal-angle limit (the template must not snap to the inner side of a thin bone, whose
// normals are opposite) and the boundary of the scan (holes) and of the template (a face
// template ends where the scan goes on into hair, ears and neck).
#include <Eigen/Core>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/surface_index.hpp"

namespace sculptor::registration {

struct CorrespondenceOptions {
  double max_distance_mm = 10.0;
  double max_normal_angle_deg = 60.0;
  bool reject_target_boundary = true;    // template->target matches on a hole's rim
  bool reject_template_boundary = true;  // target->template matches on the template's rim
  bool target_to_template = true;        // the second Chamfer direction
  int max_target_samples = 30000;        // target vertices used for it (even stride)
  // Rim to rim: each template boundary vertex is also matched to the closest point on the
  // scan's boundary edges (within max_distance_mm), a point-to-point term. For scans cut where
  // the template ends (a virtual-LUCY or model face, a face cut by the same mask); off for
  // scans that go on into hair, ears and neck, where the rim must stay free (default).
  bool match_boundaries = false;
  // A scan is only queried for closest points, which a few non-manifold edges do not disturb;
  // by default they are still an error, since they usually mean a broken segmentation.
  bool allow_nonmanifold_target = false;
  int threads = 0;
  void validate() const;
};

struct Correspondences {
  // Template vertex i -> target surface point (template->target).
  std::vector<int> vertex;
  std::vector<Eigen::Vector3d> target_point, target_normal;
  // Target point -> closest point on the template surface (target->template): triangle of
  // the template and barycentric coordinates there.
  std::vector<int> back_face;
  std::vector<Eigen::Vector3d> back_bary;
  std::vector<Eigen::Vector3d> back_point, back_normal;
  int template_candidates = 0;
  int target_candidates = 0;
};

// V, F: the current (deformed) template. target_samples: rows of target vertices to use for
// the second direction (see sample_target_vertices).
Correspondences find_correspondences(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F,
                                     const SurfaceIndex& target,
                                     const std::vector<int>& target_samples,
                                     const CorrespondenceOptions& options);

// Every k-th target vertex so that at most max_samples remain.
std::vector<int> sample_target_vertices(int num_vertices, int max_samples);

// Mean distance (mm) from the matched template vertices of V to their target points.
double mean_match_distance(const Eigen::MatrixX3d& V, const Correspondences& c);

// Throws InvalidArgument naming `what` for an empty mesh, non-finite vertices, bad indices or
// edges shared by more than two triangles.
void check_registration_mesh(const TriMesh& mesh, const char* what, bool allow_nonmanifold = false);

}  // namespace sculptor::registration
