#pragma once
// Procrustes lives in core (sculptor/core/rigid.hpp), the one rigid fitter of the library; the
// registration names stay so that sculptor::registration::procrustes keeps working.
#include "sculptor/core/rigid.hpp"

namespace sculptor::registration {

using sculptor::procrustes;
using sculptor::ProcrustesOptions;
using sculptor::SimilarityTransform;

}  // namespace sculptor::registration
