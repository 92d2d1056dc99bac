#include "sculptor/anatomy/nonneutral.hpp"

#include <random>

namespace sculptor::anatomy {

nlohmann::json NonNeutralScan::to_json() const {
  nlohmann::json j{{"state", post ? "post" : "pre"}};
  if (pose) j["jaw_pose"] = pose->to_json();
  if (expression) j["expression"] = expression->to_json();
  return j;
}

Subject NonNeutralScan::apply(const Subject& neutral) const {
  Subject s = expression ? express_face(neutral, *expression) : neutral;
  return pose ? pose_jaw(s, *pose) : s;
}

std::optional<NonNeutralScan> sample_nonneutral_scan(std::uint64_t seed, double fraction) {
  std::mt19937_64 rng(seed ^ 0x6e6f6e6e65757472ULL);  // "nonneutr"
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (!(u(rng) < fraction)) return std::nullopt;
  NonNeutralScan s;
  s.post = u(rng) >= 0.5;
  const double kind = u(rng);  // [0, 1/3) jaw, [1/3, 2/3) expression, else both
  if (kind < 1.0 / 3.0 || kind >= 2.0 / 3.0) {
    JawPose p;
    p.opening_deg = 1.0 + 3.0 * u(rng);
    s.pose = p;
  }
  if (kind >= 1.0 / 3.0) {
    FaceExpression e = sample_expression(seed ^ 0x6d696c645f657870ULL);  // "mild_exp"
    e.smile *= 0.5;
    e.lip_pucker *= 0.5;
    e.brow_raise *= 0.5;
    s.expression = e;
  }
  return s;
}

}  // namespace sculptor::anatomy
