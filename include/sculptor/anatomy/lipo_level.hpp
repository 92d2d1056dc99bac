#pragma once
// A soft-tissue (lipo) level of a virtual-LUCY subject: the same skeleton with thicker or thinner
// soft tissue, the ground truth of the lipo-level change (sculptor/applications.hpp, learn_lipo).
#include "sculptor/anatomy/anatomy.hpp"

namespace sculptor::anatomy {

// The regional soft-tissue thicknesses scaled by 1 + level where fat accumulates (cheeks over the
// molars, gonion, the chin, the mentolabial sulcus, the lower lip) and by 1 + 0.3 level over the
// nasion, glabella, zygion, philtrum and upper lip, where the tissue changes little with weight.
// The skeletal parameters, hence the bones, are unchanged. level in [-0.5, 1.5] (InvalidArgument).
AnatomyParams at_lipo_level(const AnatomyParams& params, double level);

}  // namespace sculptor::anatomy
