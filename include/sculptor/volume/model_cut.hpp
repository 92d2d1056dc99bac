#pragma once
// Step 6 of segment_ct (segment.hpp) on the jaw labels of the bone crop, with the model's skull
// fitted to the jaw surfaces (model_guide.hpp: fit_skull): the jaws re-split by the fitted jaws,
// the bone above the mandible outside the fitted maxilla cut off as cranium, and bone that is no
// skull (the hyoid, the cervical spine) removed. Each changes `labels` (CtLabel per voxel of the
// crop, with the crop's geometry) in place and returns what it moved, in voxels.
#include <cstddef>

#include "sculptor/core/volume.hpp"
#include "sculptor/model/model.hpp"
#include "sculptor/volume/model_guide.hpp"

namespace sculptor::volume {

struct JawResplit {
  std::size_t mandible_to_maxilla = 0, maxilla_to_mandible = 0;
};

// A jaw voxel within options.resplit_within_mm of the other fitted jaw (or inside it) and
// closer to it than to its own fitted jaw by options.resplit_closer_mm goes to the other jaw.
JawResplit resplit_jaws_by_model(VolumeU8& labels, const SculptorModel& model,
                                 const SkullFit& skull, const ModelGuideOptions& options,
                                 int threads);

// Maxilla voxels farther than options.maxilla_margin_mm outside the fitted model maxilla become
// Cranium; returns their count.
std::size_t cut_cranium_by_model(VolumeU8& labels, const SculptorModel& model,
                                 const SkullFit& skull, const ModelGuideOptions& options,
                                 int threads);

struct OtherBone {
  std::size_t from_mandible = 0, from_cranium = 0;
};

// Removed: mandible pieces wholly farther than the margin from the fitted mandible (the hyoid, a
// vertebra seeded from the chin), and cranium pieces wholly below the top of the fitted mandible
// (less 5 mm: the atlas, the axis; a cranium reaches far above it).
OtherBone remove_other_bone_by_model(VolumeU8& labels, const SculptorModel& model,
                                     const SkullFit& skull, const ModelGuideOptions& options);

}  // namespace sculptor::volume
