#pragma once
// Scans with a non-neutral facial expression (synthetic LUCY): the face moves by smooth
// displacement fields anchored at its soft-tissue landmarks; the bones do not move. The paper
// neutralises such scans before learning shape and trait (eq. E_L); these give that stage work
// with a known answer (the neutral face is the subject's post-op face).
#include <cstdint>
#include <nlohmann/json.hpp>

#include "sculptor/anatomy/anatomy.hpp"

namespace sculptor::anatomy {

struct FaceExpression {
  double smile = 0.0;       // 0..1: mouth corners up, back and out, cheeks raised, lips stretched
  double lip_pucker = 0.0;  // 0..1: lips forward, mouth corners toward the midline
  double brow_raise = 0.0;  // 0..1: brows and the skin above them up
  nlohmann::json to_json() const;
  static FaceExpression from_json(const nlohmann::json& j);  // throws FormatError naming the field
  void validate() const;  // each within 0..1
};

// The subject scanned with `expression` (topology and bones unchanged; landmarks are vertex ids
// and follow the face).
Subject express_face(const Subject& neutral, const FaceExpression& expression);

// One dominant expression (smile, pucker or brow raise) of strength 0.4-1, the others below 0.2.
FaceExpression sample_expression(std::uint64_t seed);
// Whether the virtual LUCY subject of `seed` also has an expression scan (about `fraction`).
bool has_expression_scan(std::uint64_t seed, double fraction);

}  // namespace sculptor::anatomy
