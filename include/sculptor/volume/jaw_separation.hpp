#pragma once
// Step 3 of segment_ct (segment.hpp): mandible and maxilla separated in the bone mask. Seeds
// (a landmark file, and automatic markers: the chin, the top of the bone, the spine, the
// occlusal plane and the crowns on either side of it), then a seeded watershed on the bone's
// inside depth: labels flood from thick bone toward thin bone, so fronts meet at the thin
// contacts (teeth in occlusion, the condyle in its fossa); pieces left without a label join the
// jaw within reach or are removed.
//
//   const JawLabels jaws = separate_jaws(bone, levels, options);
// or step by step:
//   const BonePieces pieces = bone_pieces(bone, options);
//   const JawSeeds seeds = jaw_seeds(bone, pieces, levels, options);
//   VolumeU8 labels = seeded_watershed(pieces, seeds, options.separate_jaws);
//   attach_loose_pieces(labels, pieces, seeds.occlusal, options);
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "sculptor/core/volume.hpp"
#include "sculptor/io/landmarks_io.hpp"
#include "sculptor/volume/bone.hpp"
#include "sculptor/volume/intensity_levels.hpp"
#include "sculptor/volume/segment.hpp"

namespace sculptor::volume {

// Spine seeds flood with this label (not a CtLabel); attach_loose_pieces turns it into Removed.
inline constexpr std::uint8_t kSpineSeedLabel = 7;

// The bone mask's 6-connected pieces, those of at least SegmentOptions::min_component_ml (the
// core the watershed floods) and the core's inside depth.
struct BonePieces {
  std::vector<int> component;  // piece of each crop voxel (1..num_components; 0 = not bone)
  int num_components = 0;
  VolumeU8 core;  // 1 = in a piece of at least the minimum size (the crop's grid)
  VolumeF depth;  // distance to the core's outside, mm (anatomy::inside_depth_mm)
};
BonePieces bone_pieces(const BoneMask& bone, const SegmentOptions& options);

// The occlusal plane y = a + b z + c (x - mid_x), mm, fitted to the enamel.
struct OcclusalPlane {
  bool found = false;
  Eigen::Vector3d coeffs = Eigen::Vector3d::Zero();  // a, b, c
  Eigen::Vector3d mid = Eigen::Vector3d::Zero();     // centre of the core's box
  double y(const Eigen::Vector3d& x) const {
    return coeffs(0) + coeffs(1) * x.z() + coeffs(2) * (x.x() - mid.x());
  }
};

struct JawSeeds {
  std::vector<std::size_t> mandible, maxilla, spine;  // crop voxel indices, in seeding order
  OcclusalPlane occlusal;
  bool from_landmarks = false;  // both jaws seeded from landmarks
  bool chin_in_view = true;     // false: no mandible is seeded from the automatic markers
  std::string description;      // SegmentReport::seeds
  std::vector<std::string> warnings;
};

// Core voxels within 3 mm of the landmarks named as mandible (menton, pogonion, gonion_left, ...)
// or maxilla (ANS, PNS, nasion, orbitale_left, ...) points; others are ignored.
JawSeeds landmark_jaw_seeds(const VolumeU8& core, const io::LandmarkSet& landmarks);

// The automatic markers added to `seeds` (after the landmarks' when given): the chin (the bone
// farthest forward and down, checked against incisors in a class II bite), the top of the bone
// (maxilla or cranium), the spine (the lowest posterior midline bone, when it lies well behind the
// chin and reaches its level), the adult bounds of the mandible from the chin, and the occlusal
// plane fitted to the enamel (> cortical peak + 600 HU) with the crowns on either side of it grown
// into their crowns. Sets chin_in_view (anterior bone running out of the bottom of the grid is no
// chin) and occlusal.
void add_automatic_jaw_seeds(JawSeeds& seeds, const BoneMask& bone, const BonePieces& pieces,
                             const IntensityLevels& levels);

// The seeds for SegmentOptions: landmarks (when given and the jaws are separated), then the
// automatic markers; no seeds when separate_jaws is off.
JawSeeds jaw_seeds(const BoneMask& bone, const BonePieces& pieces, const IntensityLevels& levels,
                   const SegmentOptions& options);

// Labels of the core (the crop's grid): flooded from the seeds, deepest frontier voxel first
// (buckets of 0.05 mm of depth, first in first out within one), spine seeds as kSpineSeedLabel,
// mandible seeds only when the chin is in view or landmarks gave them. With separate_jaws off
// the whole core is maxilla.
VolumeU8 seeded_watershed(const BonePieces& pieces, const JawSeeds& seeds, bool separate_jaws);

// Bone without a label (pieces below the minimum size, pieces no seed reached) joins the jaw
// whose label reaches it within attach_mm (with an occlusal plane: the jaw on its side of the
// plane), else is Removed; the spine's label becomes Removed. Returns the removed voxels.
std::size_t attach_loose_pieces(VolumeU8& labels, const BonePieces& pieces,
                                const OcclusalPlane& occlusal, const SegmentOptions& options);

struct JawLabels {
  VolumeU8 labels;  // CtLabel per crop voxel (0 = not bone): Mandible, Maxilla, Removed
  OcclusalPlane occlusal;
  std::string seeds;  // how the seeds were found
  double mandible_ml = 0, maxilla_ml = 0, removed_ml = 0;
  std::vector<std::string> warnings;
};

// All of step 3. Throws NumericalError when no bone piece reaches min_component_ml.
JawLabels separate_jaws(const BoneMask& bone, const IntensityLevels& levels,
                        const SegmentOptions& options);

}  // namespace sculptor::volume
