#pragma once
// The real-template path of generate_subject (generate_real.cpp).
#include "sculptor/anatomy/anatomy.hpp"

namespace sculptor::anatomy::detail {

Subject generate_real_subject(const AnatomyParams& params, const AnatomyOptions& options);

}  // namespace sculptor::anatomy::detail
