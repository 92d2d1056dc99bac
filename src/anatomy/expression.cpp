#include "sculptor/anatomy/expression.hpp"

#include <array>
#include <cmath>
#include <random>
#include <string>

#include "anatomy/geometry.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::anatomy {
namespace {

Eigen::Vector3d facial_point(const Subject& s, const std::string& name) {
  for (const VertexLandmark& l : s.facial)
    if (l.name == name) return landmark_position(s, l);
  throw InvalidArgument("express_face: the subject has no facial landmark " + name);
}

// A displacement `d` (mm) at `anchor`, falling off as a Gaussian of width `sigma` (mm).
struct Handle {
  Eigen::Vector3d anchor, d;
  double sigma = 10;
  bool brow = false;  // fades out below the brow line (the lids stay)
};

}  // namespace

nlohmann::json FaceExpression::to_json() const {
  return {{"smile", smile}, {"lip_pucker", lip_pucker}, {"brow_raise", brow_raise}};
}

FaceExpression FaceExpression::from_json(const nlohmann::json& j) {
  FaceExpression e;
  auto get = [&](const char* key, double& out) {
    if (!j.contains(key)) return;
    if (!j[key].is_number()) throw FormatError(fmt::format("expression.{}: expected a number", key));
    out = j[key].get<double>();
  };
  get("smile", e.smile);
  get("lip_pucker", e.lip_pucker);
  get("brow_raise", e.brow_raise);
  e.validate();
  return e;
}

void FaceExpression::validate() const {
  const std::array<std::pair<const char*, double>, 3> v{
      {{"smile", smile}, {"lip_pucker", lip_pucker}, {"brow_raise", brow_raise}}};
  for (const auto& [name, x] : v)
    SCULPTOR_CHECK(std::isfinite(x) && x >= 0 && x <= 1, InvalidArgument,
                   "FaceExpression.{} is {}, expected 0..1", name, x);
}

Subject express_face(const Subject& neutral, const FaceExpression& e) {
  e.validate();
  Subject s = neutral;
  const Eigen::Vector3d cl = facial_point(neutral, "cheilion_left");
  const Eigen::Vector3d cr = facial_point(neutral, "cheilion_right");
  const Eigen::Vector3d ls = facial_point(neutral, "labrale_superius");
  const Eigen::Vector3d li = facial_point(neutral, "labrale_inferius");
  const Eigen::Vector3d el = 0.5 * (facial_point(neutral, "exocanthion_left") +
                                    facial_point(neutral, "endocanthion_left"));
  const Eigen::Vector3d er = 0.5 * (facial_point(neutral, "exocanthion_right") +
                                    facial_point(neutral, "endocanthion_right"));
  std::vector<Handle> h;
  // Smile (zygomaticus major): corners up/back/out, the cheek over them up and forward, the
  // upper lip slightly up.
  for (const auto& [c, sx] : {std::pair{cl, 1.0}, std::pair{cr, -1.0}}) {
    h.push_back({c, e.smile * Eigen::Vector3d(2.5 * sx, 4.0, -2.0), 10.0});
    h.push_back({c + Eigen::Vector3d(14 * sx, 16, 4), e.smile * Eigen::Vector3d(0.5 * sx, 2.5, 1.5), 13.0});
    // Pucker (orbicularis oris): corners toward the midline and forward.
    h.push_back({c, e.lip_pucker * Eigen::Vector3d(-4.0 * sx, 0.0, 2.5), 8.0});
  }
  h.push_back({ls, e.smile * Eigen::Vector3d(0, 1.0, -0.5) + e.lip_pucker * Eigen::Vector3d(0, 0, 4.5), 8.0});
  h.push_back({li, e.lip_pucker * Eigen::Vector3d(0, 0.5, 4.5), 8.0});
  // Brow raise (frontalis): the skin above the eyes up, fading out over the lids.
  const double brow_y = 0.5 * (el.y() + er.y()) + 4.0;
  for (const Eigen::Vector3d& eye : {el, er})
    h.push_back({eye + Eigen::Vector3d(0, 14, 2), e.brow_raise * Eigen::Vector3d(0, 5.0, 0.5), 14.0, true});
  for (Eigen::Index v = 0; v < s.face.V.rows(); ++v) {
    const Eigen::Vector3d x = neutral.face.V.row(v).transpose();
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (const Handle& k : h) {
      double w = detail::gauss((x - k.anchor).norm(), k.sigma);
      if (k.brow) w *= detail::smoothstep(brow_y - 6.0, brow_y + 4.0, x.y());
      d += w * k.d;
    }
    s.face.V.row(v) = (x + d).transpose();
  }
  return s;
}

FaceExpression sample_expression(std::uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0x657870725f736361ULL);  // "expr_sca"
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::array<double, 3> a{0.2 * u(rng), 0.2 * u(rng), 0.2 * u(rng)};
  a[static_cast<size_t>(std::min(2.0, std::floor(3.0 * u(rng))))] = 0.4 + 0.6 * u(rng);
  return {a[0], a[1], a[2]};
}

bool has_expression_scan(std::uint64_t seed, double fraction) {
  std::mt19937_64 rng(seed ^ 0x657870725f686173ULL);  // "expr_has"
  return std::uniform_real_distribution<double>(0.0, 1.0)(rng) < fraction;
}

}  // namespace sculptor::anatomy
