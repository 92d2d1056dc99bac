#pragma once
// Pre- or post-op scans of the virtual LUCY that are not quite neutral: the paper assumes that
// "each data has a minor pose and expression variation" and neutralises every scan before
// learning shape and trait (eq. E_L). A share of the synthetic subjects has one of its two
// scans taken with the jaw slightly open (1-4 deg, anatomy/jaw_pose.hpp), a mild expression
// (anatomy/expression.hpp, half the strength of the extra expression scans), or both; the
// neutral scan is kept as ground truth.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/expression.hpp"
#include "sculptor/anatomy/jaw_pose.hpp"

namespace sculptor::anatomy {

struct NonNeutralScan {
  bool post = false;  // which scan: false = pre-op, true = post-op
  std::optional<JawPose> pose;
  std::optional<FaceExpression> expression;
  // {"state": "pre"|"post", "jaw_pose": {...} (absent when neutral), "expression": {...}}
  nlohmann::json to_json() const;
  // The scan as taken: the expression on the neutral face, then the jaw pose.
  Subject apply(const Subject& neutral) const;
};

// Whether the subject of `seed` has a non-neutral pre- or post-op scan (about `fraction` of
// the subjects; its own random stream, so the subject's other data does not change), and which.
// Pre or post with equal odds; jaw only, expression only or both with equal odds; opening
// 1-4 deg about the condyle axis (no translation); expression = sample_expression at half
// strength (dominant 0.2-0.5).
std::optional<NonNeutralScan> sample_nonneutral_scan(std::uint64_t seed, double fraction);

}  // namespace sculptor::anatomy
