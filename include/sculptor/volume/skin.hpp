#pragma once
// The head's soft tissue in segment_ct (segment.hpp): the head region (step 2, what lies against
// the head cut off), the skin mask (step 4) and the face surface (step 5).
//
//   const HeadRegion head = head_region(c.hu, c.levels, options);
//   const SkinMask skin = skin_mask(c.hu, head.mask, c.levels, options);
//   const FaceSurface face = face_surface(c.hu, skin, c.levels, mandible, skull, options);
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/volume.hpp"
#include "sculptor/volume/intensity_levels.hpp"
#include "sculptor/volume/model_guide.hpp"
#include "sculptor/volume/segment.hpp"

namespace sculptor::volume {

struct HeadRegion {
  VolumeU8 mask;  // 1 = head, on the CT's grid
  double objects_removed_ml = 0;
  std::vector<std::string> warnings;
};

// The head without head rests, tables, masks against it (cut at their narrow contacts: tissue on
// 2 mm blocks opened by 4 mm, pieces under 40 ml that touch it kept; masks.hpp head_region);
// with SegmentOptions::remove_objects off, the whole grid.
HeadRegion head_region(const VolumeI16& ct, const IntensityLevels& levels,
                       const SegmentOptions& options);

struct SkinMask {
  VolumeU8 solid;  // 1 = inside the skin, on the CT's grid
  double head_ml = 0;
};

// Voxels >= the skin iso inside the head, their largest piece, cavities filled in 3D and then per
// slice across the axial voxel axis (the one nearest the model's up).
SkinMask skin_mask(const VolumeI16& ct, const VolumeU8& head, const IntensityLevels& levels,
                   const SegmentOptions& options);

// The skin's closed surface: block means (SegmentOptions::face_resolution_mm) of a field equal to
// the CT near the skin and pushed to the soft-tissue peak inside, the air peak outside, padded by
// a block of air, contoured at the skin iso (largest piece, options' smoothing and
// face_target_vertices).
TriMesh skin_surface(const VolumeI16& ct, const SkinMask& skin, const IntensityLevels& levels,
                     const SegmentOptions& options);

// The skin in front of the condyles: the faces whose corners all lie at or in front of the
// mandible's most posterior point (without a mandible, the skin's middle along z).
TriMesh crop_in_front_of_condyles(const TriMesh& skin, const TriMesh& mandible);

struct FaceSurface {
  TriMesh face;
  std::vector<std::string> warnings;
};

// skin_surface, cropped (SegmentOptions::crop_face) where the fitted model's face ends when the
// skull was fitted (ModelGuideOptions::cut_face; crop_to_model_face), else, or when that fit
// fails, in front of the condyles.
FaceSurface face_surface(const VolumeI16& ct, const SkinMask& skin, const IntensityLevels& levels,
                         const TriMesh& mandible, const SkullFit& skull,
                         const SegmentOptions& options);

}  // namespace sculptor::volume
