#pragma once
// Iso-surfaces of a scalar volume with VTK 9.1 (VTK stays inside src/volume/surface.cpp):
// flying edges at sub-voxel precision, windowed-sinc smoothing (volume-preserving low-pass),
// removal of small components, quadric decimation to a target vertex count.
#include "sculptor/core/mesh.hpp"
#include "sculptor/core/volume.hpp"

namespace sculptor::volume {

struct SurfaceOptions {
  double iso = 0.0;                  // contour value of the field
  int smoothing_iterations = 15;     // vtkWindowedSincPolyDataFilter; 0 = none
  double smoothing_passband = 0.1;   // lower = smoother (VTK's pass band, 0..2)
  int target_vertices = 0;           // vtkQuadricDecimation when > 0 and fewer than produced
  bool largest_component_only = false;
  double min_component_area_mm2 = 0.0;  // components with less area are removed
};

// The surface where `field` crosses options.iso, in the field's world frame (model frame, mm),
// outward normals (toward lower values). The field should be below iso on its border for closed
// surfaces (the caller pads). Returns an empty mesh when the field never crosses iso.
TriMesh extract_surface(const VolumeF& field, const SurfaceOptions& options);

}  // namespace sculptor::volume
