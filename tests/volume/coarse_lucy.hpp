#pragma once
// One coarse virtual-LUCY subject and its CT at 1 x 1 x 1.5 mm, 190 x 190 in-plane (the
// robustness suite's size; ~5 s to make): the fixture of the volume tests.
#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/ct_synthesis.hpp"

namespace sculptor::test {

struct CoarseLucy {
  anatomy::Subject subject;
  VolumeI16 hu;
};

inline CoarseLucy make_coarse_lucy(std::uint64_t seed) {
  anatomy::AnatomyOptions ao;
  ao.resolution = anatomy::AnatomyResolution::coarse();
  CoarseLucy out;
  out.subject = anatomy::generate_subject(anatomy::sample_params(seed), ao);
  anatomy::CtSynthesisOptions o;
  o.spacing_mm = {1.0, 1.0, 1.5};
  o.dims = {190, 190, 0};
  o.samples = 2;
  out.hu = anatomy::synthesize_ct(anatomy::subject_ct_structures(out.subject), o).hu;
  return out;
}

}  // namespace sculptor::test
