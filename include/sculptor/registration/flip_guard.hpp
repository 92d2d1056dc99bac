#pragma once
// Guard against fold-overs: after a non-rigid stage, triangles whose normal turned by more than
// ~84 degrees against the (rigidly aligned) template, or whose area collapsed, are repaired by
// making the displacement locally smoother. The displacement D = V - reference is replaced on
// the vertices of the bad triangles and a ring around them by the mean of its neighbours'
// (Jacobi sweeps, neighbours outside the region held fixed); the ring grows while bad triangles
// remain. A locally constant displacement is a translated copy of the template, which cannot be
// flipped, so the repair converges; the rest of the mesh is untouched. This is the "back off /
// stiffen locally" step: it only acts where the data term has folded the surface.
#include <Eigen/Core>

namespace sculptor::registration {

struct FlipRepairOptions {
  double max_normal_turn_deg = 84.0;  // a triangle is bad beyond this (90 = flipped)
  double min_area_ratio = 0.02;       // ... or below this fraction of its reference area
  int max_rounds = 40;                // repair rounds (each 8 Jacobi sweeps)
};

struct FlipRepairReport {
  int bad_before = 0;       // bad triangles found (flipped, near-flipped or collapsed)
  int bad_after = 0;        // left after the repair (0 unless max_rounds ran out)
  int vertices_moved = 0;   // vertices whose position the repair changed
  int rounds = 0;
};

// Counts the triangles of V (with faces F) that are bad relative to `reference`.
int count_bad_triangles(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& reference,
                        const Eigen::MatrixX3i& F, const FlipRepairOptions& options = {});

// Repairs V in place (see above). V and reference have the same rows; F indexes both.
FlipRepairReport repair_flips(Eigen::MatrixX3d& V, const Eigen::MatrixX3d& reference,
                              const Eigen::MatrixX3i& F, const FlipRepairOptions& options = {});

}  // namespace sculptor::registration
