#pragma once
// Rigid / similarity ICP, point-to-plane, trimmed (Chen & Medioni 1992; Chetverikov et al.
// 2002 for the trimming): the baseline "plain rigid ICP" and a refinement after Procrustes.
#include <Eigen/Core>
#include <limits>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/procrustes.hpp"

namespace sculptor {
class SurfaceIndex;  // core/surface_index.hpp
}

namespace sculptor::registration {

struct IcpOptions {
  int max_iterations = 50;
  bool with_scale = false;
  bool point_to_plane = true;   // false: point-to-point (Umeyama on the matches)
  double trim_fraction = 0.9;   // keep the closest 90 % of the matches each iteration (0, 1]
  double max_distance_mm = std::numeric_limits<double>::infinity();  // matches farther: dropped
  double max_normal_angle_deg = 90.0;  // source/target normals further apart: dropped
  bool reject_boundary = true;         // matches on the target's boundary (holes): dropped
  double convergence_mm = 1e-6;        // stop when no point moves more than this
  int threads = 0;                     // 0 = all available (OpenMP)
  void validate() const;
};

struct IcpResult {
  SimilarityTransform transform;  // source -> target
  int iterations = 0;
  double rms_mm = 0.0;            // over the kept matches of the last iteration
  std::vector<double> rms_history_mm;
};

// Aligns source (a mesh whose vertex normals give the normal test; its triangles may be empty
// when max_normal_angle_deg >= 180) to the target surface, starting from `initial`.
IcpResult icp(const TriMesh& source, const TriMesh& target, const IcpOptions& options = {},
              const SimilarityTransform& initial = {});
// The same for source points with their normals (empty when max_normal_angle_deg >= 180) against
// a target already indexed (several ICP runs on one target build its index once).
IcpResult icp(const Eigen::MatrixX3d& source, const Eigen::MatrixX3d& source_normals, const SurfaceIndex& target,
              const IcpOptions& options = {}, const SimilarityTransform& initial = {});

}  // namespace sculptor::registration
