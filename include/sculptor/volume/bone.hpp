#pragma once
// Steps 2 and 5 of segment_ct (segment.hpp) for the bone: its mask on a crop of the CT around the
// bone, and the closed surface of one label of that crop.
//
//   BoneMask b = bone_mask(c.hu, head.mask, c.levels);   // hysteresis
//   fill_marrow(b, c.levels);
//   TriMesh m = bone_surface(b, jaws.labels, CtLabel::Mandible, c.levels, options);
#include <Eigen/Core>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/volume.hpp"
#include "sculptor/volume/intensity_levels.hpp"
#include "sculptor/volume/segment.hpp"

namespace sculptor::volume {

// The bone on a crop of the CT: the box of the voxels at or above the bone threshold inside the
// head, padded by 4 voxels (clipped to the grid).
struct BoneMask {
  Eigen::Vector3i first_voxel =
      Eigen::Vector3i::Zero();                        // the crop's voxel (0, 0, 0) in the CT grid
  Eigen::Vector3i ct_dims = Eigen::Vector3i::Zero();  // the CT grid's size
  VolumeI16 hu;   // the CT on the crop (HU); its geometry is the crop's, in the model frame
  VolumeU8 mask;  // 1 = bone, on the same grid
};

// Hysteresis: the 6-connected pieces of voxels >= bone_iso_hu inside `head` (1 = head, on the
// CT's grid) that hold a voxel >= bone_threshold_hu. Throws NumericalError when no voxel of the
// head reaches the bone threshold.
BoneMask bone_mask(const VolumeI16& ct, const VolumeU8& head, const IntensityLevels& levels);

// Marrow into the mask: the holes of its closing (one voxel) and the voxels the closing added
// deep inside it (not within a voxel of its outside: thin cancellous layers such as the palate's),
// each such piece kept when its mean is at least a quarter of the way from soft tissue to the
// bone iso (air sinuses and soft-tissue cavities stay out). Crevices the closing bridged at the
// outer surface stay out.
void fill_marrow(BoneMask& bone, const IntensityLevels& levels);

// The closed surface of the crop's voxels with label `which` (labels: CtLabel per voxel of the
// crop), in the model frame (mm): a field that equals the CT near the label's boundary, pushed
// above the iso inside the label (the cortical peak) and below it elsewhere (the soft-tissue
// peak; bone voxels of other labels within 2 voxels just below the iso), contoured at the bone
// iso by flying edges (surface.hpp) with options' smoothing and bone_target_vertices; pieces under
// 10 mm^2 dropped. Empty when no voxel has the label.
TriMesh bone_surface(const BoneMask& bone, const VolumeU8& labels, CtLabel which,
                     const IntensityLevels& levels, const SegmentOptions& options);

}  // namespace sculptor::volume
