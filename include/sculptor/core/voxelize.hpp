#pragma once
// Partial-volume voxelisation of closed meshes: the fraction of each voxel inside the mesh.
#include "sculptor/core/mesh.hpp"
#include "sculptor/core/volume.hpp"

namespace sculptor {

struct VoxelizeOptions {
  // Rays per voxel side across the ray axis (samples^2 rays per voxel column); along the ray
  // the coverage is exact from the crossing points. 3 resolves a 0.5-voxel feature to ~10 %.
  int samples = 3;
  int threads = 0;  // 0 = all (OpenMP); the result does not depend on the count
  void validate() const;
};

// Fraction in [0, 1] of every voxel of `grid` (its dims, spacing, origin, direction; its voxels
// are ignored) that lies inside the closed, consistently oriented mesh (even-odd rule, so
// nested closed components such as a marrow cavity subtract). Rays run along the grid's j axis.
// Throws InvalidArgument for an empty grid, non-finite vertices or out-of-range indices.
VolumeF voxel_coverage(const TriMesh& closed_mesh, const VolumeF& grid,
                       const VoxelizeOptions& options = {});

}  // namespace sculptor
