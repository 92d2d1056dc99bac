#pragma once
// Orthognathic surgery on a synthetic subject: bone segments move rigidly by a plan, the soft
// tissue follows by soft-to-hard response ratios with a smooth spatial fall-off. Pre/post pairs
// of this kind are what the paper's trait space is learned from (d = T_post - T_pre).
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "sculptor/anatomy/anatomy.hpp"

namespace sculptor::anatomy {

// Segment movements in mm, in the model frame (+Z forward, +Y up).
struct SurgeryPlan {
  double bsso_mm = 0.0;              // bilateral sagittal split: + advancement, - setback
  double lefort_advance_mm = 0.0;    // Le Fort I: + advancement, - setback
  double lefort_impaction_mm = 0.0;  // Le Fort I: + upward (impaction), - downgraft
  double genioplasty_mm = 0.0;       // sliding genioplasty: + advancement
  std::string name() const;          // "BSSO advancement 5.0 mm + genioplasty 3.0 mm", ...
  nlohmann::json to_json() const;
};

// Soft-tissue / hard-tissue movement ratios (horizontal), mid-range values of the reviews of
// Joss et al. 2010 (BSSO) and San Miguel Moragas et al. 2015 (Le Fort I); docs/anatomy.md.
struct SoftTissueResponse {
  double soft_pogonion = 0.95;  // of the bony pogonion's movement (0.9-1.0)
  double soft_b = 0.9;          // of B-point's
  double lower_lip = 0.7;       // labrale inferius, of the lower incisor's (0.6-0.8)
  double upper_lip = 0.65;      // labrale superius, of the upper incisor's (0.5-0.8)
  double subnasale = 0.55;      // of A-point's
  double pronasale = 0.25;      // of A-point's (0.2-0.3)
  double falloff_mm = 14.0;     // Gaussian radius of each response on the face surface
  void validate() const;
};

// Moves the mandible's distal (tooth-bearing) segment, the chin segment and the Le Fort I
// segment of the maxilla, then the face. The topology is kept (vertex i stays vertex i): the
// osteotomy gaps are bridged by a short smooth blend (8 mm in the ramus, 3 mm at the Le Fort and
// genioplasty lines) instead of cut surfaces.
Subject apply_surgery(const Subject& pre, const SurgeryPlan& plan,
                      const SoftTissueResponse& response = {});

// A plan typical for the pre-op subject's class: II -> BSSO advancement or bimaxillary, optional
// genioplasty; III -> BSSO setback, Le Fort advancement or bimaxillary; I -> Le Fort impaction
// or genioplasty. The sagittal jaw movements bring the overjet to 2-3 mm (class I occlusion).
SurgeryPlan sample_plan(std::uint64_t seed, const Measurements& pre);

}  // namespace sculptor::anatomy
