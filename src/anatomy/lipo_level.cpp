#include "sculptor/anatomy/lipo_level.hpp"

#include <cmath>

#include "sculptor/core/error.hpp"

namespace sculptor::anatomy {

AnatomyParams at_lipo_level(const AnatomyParams& params, double level) {
  SCULPTOR_CHECK(std::isfinite(level) && level >= -0.5 && level <= 1.5, InvalidArgument,
                 "lipo level {} outside [-0.5, 1.5] (the scale of the soft tissue minus 1)", level);
  AnatomyParams p = params;
  SoftTissueThickness& t = p.soft_tissue;
  for (double* v : {&t.buccal, &t.gonion, &t.menton, &t.pogonion, &t.soft_b, &t.labrale_inferius}) *v *= 1.0 + level;
  for (double* v : {&t.glabella, &t.nasion, &t.zygion, &t.mid_philtrum, &t.labrale_superius}) *v *= 1.0 + 0.3 * level;
  return p;
}

}  // namespace sculptor::anatomy
