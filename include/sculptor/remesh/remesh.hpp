#pragma once
// Re-meshing of a surface into a different triangulation (VTK: linear subdivision, then quadric
// decimation): registration targets that share the shape of a synthetic subject but not its
// vertices, as a segmented scan would. Kept out of the registration library so that only the
// tests, benchmarks and tools that make such targets link VTK.
#include <cstdint>

#include "sculptor/core/mesh.hpp"

namespace sculptor::remesh {

struct RemeshOptions {
  int target_vertices = 20000;  // approximate vertex count of the result
  double noise_mm = 0.0;        // Gaussian noise added along each vertex normal (sigma)
  std::uint64_t seed = 1;       // for the noise
  void validate() const;
};

// Subdivides until the mesh has at least 4x target_vertices, then decimates to about
// target_vertices; drops degenerate triangles. The result's vertices are not the input's.
TriMesh remesh(const TriMesh& mesh, const RemeshOptions& options = {});

}  // namespace sculptor::remesh
