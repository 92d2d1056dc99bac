#include "sculptor/anatomy/surgery.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>

#include "sculptor/core/error.hpp"

namespace sculptor::anatomy {
namespace {

const VertexLandmark& find_landmark(const Subject& s, const std::string& name) {
  for (const auto* set : {&s.skeletal, &s.facial})
    for (const VertexLandmark& l : *set)
      if (l.name == name) return l;
  throw InvalidArgument(fmt::format("apply_surgery: the subject has no landmark '{}'", name));
}

Eigen::Vector3d at(const Subject& s, const std::string& name) {
  return landmark_position(s, find_landmark(s, name));
}

// 0 below a, 1 above b, smooth in between.
double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

}  // namespace

std::string SurgeryPlan::name() const {
  std::vector<std::string> parts;
  if (bsso_mm > 0) parts.push_back(fmt::format("BSSO advancement {:.1f} mm", bsso_mm));
  if (bsso_mm < 0) parts.push_back(fmt::format("BSSO setback {:.1f} mm", -bsso_mm));
  if (lefort_advance_mm > 0)
    parts.push_back(fmt::format("Le Fort I advancement {:.1f} mm", lefort_advance_mm));
  if (lefort_advance_mm < 0)
    parts.push_back(fmt::format("Le Fort I setback {:.1f} mm", -lefort_advance_mm));
  if (lefort_impaction_mm > 0)
    parts.push_back(fmt::format("Le Fort I impaction {:.1f} mm", lefort_impaction_mm));
  if (lefort_impaction_mm < 0)
    parts.push_back(fmt::format("Le Fort I downgraft {:.1f} mm", -lefort_impaction_mm));
  if (genioplasty_mm != 0) parts.push_back(fmt::format("genioplasty {:+.1f} mm", genioplasty_mm));
  if (parts.empty()) return "none";
  std::string out = parts[0];
  for (std::size_t i = 1; i < parts.size(); ++i) out += " + " + parts[i];
  return out;
}

nlohmann::json SurgeryPlan::to_json() const {
  return {{"name", name()},
          {"bsso_mm", bsso_mm},
          {"lefort_advance_mm", lefort_advance_mm},
          {"lefort_impaction_mm", lefort_impaction_mm},
          {"genioplasty_mm", genioplasty_mm},
          {"units", "mm, +Z forward, +Y up"}};
}

void SoftTissueResponse::validate() const {
  for (double r : {soft_pogonion, soft_b, lower_lip, upper_lip, subnasale, pronasale})
    SCULPTOR_CHECK(r >= 0 && r <= 1.5, InvalidArgument,
                   "SoftTissueResponse: ratio {} outside 0..1.5", r);
  SCULPTOR_CHECK(falloff_mm > 0, InvalidArgument,
                 "SoftTissueResponse.falloff_mm is {}, expected > 0", falloff_mm);
}

Subject apply_surgery(const Subject& pre, const SurgeryPlan& plan, const SoftTissueResponse& r) {
  r.validate();
  for (double v :
       {plan.bsso_mm, plan.lefort_advance_mm, plan.lefort_impaction_mm, plan.genioplasty_mm})
    SCULPTOR_CHECK(std::isfinite(v) && std::abs(v) <= 20.0, InvalidArgument,
                   "SurgeryPlan: movement {} mm outside -20..20", v);
  Subject post = pre;
  const Eigen::Vector3d gonion = at(pre, "gonion_left"), b_point = at(pre, "B_point");
  const Eigen::Vector3d menton = at(pre, "menton"), ans = at(pre, "ANS");

  // Mandible: the distal segment (everything ahead of the ramus split and below the occlusal
  // level) moves by bsso_mm; the coronoid and the upper ramus stay with the condyle, as in a
  // sagittal split (the cut runs above the lingula and down the external oblique line), so an
  // advancement does not push the coronoid into the zygomatic buttress. The chin below 60 % of
  // the way from menton to B-point and ahead of B - 20 mm moves by genioplasty_mm in addition.
  const double z_split = gonion.z() + 2.0;
  const double y_split = at(pre, "upper_first_molar_cusp_left").y() + 4.0;
  const double y_chin = menton.y() + 0.6 * (b_point.y() - menton.y());
  // Each blend is a warp; it stays one-to-one (no crossings in the moved mesh) while a movement
  // that compresses the blend zone (a setback across a blend rising forward, an impaction across
  // one falling upward) is at most 0.75 of the zone's width / 1.5 (smoothstep's steepest slope):
  // zones are widened to 2 mm per mm of such movement. Narrow zones had folded the post-op
  // maxilla of every impaction over 2 mm and the mandible of setbacks over 5.3 mm.
  auto blend_width = [](double base, double compression_mm) { return std::max(base, 2.0 * std::max(compression_mm, 0.0)); };
  const double w_split = blend_width(8.0, -plan.bsso_mm);
  // The occlusal-level zone (z moves with y there, a shear) widens with large movements too:
  // the flat triangles of a thin, strongly sheared ramus plate crossed (coarse meshes, 9 mm).
  const double w_occlusal = blend_width(10.0, 0.75 * std::abs(plan.bsso_mm));
  const double w_chin = blend_width(4.0, -plan.genioplasty_mm);
  auto mandible_shift = [&](const Eigen::Vector3d& p) {
    const double distal =
        smoothstep(z_split, z_split + w_split, p.z()) * (1.0 - smoothstep(y_split, y_split + w_occlusal, p.y()));
    const double chin = (1.0 - smoothstep(y_chin - 1.5, y_chin + 1.5, p.y())) *
                        smoothstep(b_point.z() - 20.0 - 0.5 * w_chin, b_point.z() - 20.0 + 0.5 * w_chin, p.z());
    return Eigen::Vector3d(0, 0, distal * plan.bsso_mm + chin * plan.genioplasty_mm);
  };
  // Maxilla: below the Le Fort I line (2 mm above ANS) the segment moves.
  const double y_lefort = ans.y() + 2.0;
  const double w_lefort = blend_width(3.0, 1.5 * plan.lefort_impaction_mm);
  auto maxilla_shift = [&](const Eigen::Vector3d& p) {
    const double w = 1.0 - smoothstep(y_lefort, y_lefort + w_lefort, p.y());
    return Eigen::Vector3d(0, w * plan.lefort_impaction_mm, w * plan.lefort_advance_mm);
  };
  for (Eigen::Index v = 0; v < pre.mandible.V.rows(); ++v)
    post.mandible.V.row(v) += mandible_shift(pre.mandible.V.row(v).transpose()).transpose();
  for (Eigen::Index v = 0; v < pre.maxilla.V.rows(); ++v)
    post.maxilla.V.row(v) += maxilla_shift(pre.maxilla.V.row(v).transpose()).transpose();

  // Soft tissue: each response point moves by ratio x its bone's horizontal movement (the
  // vertical part follows fully for impaction); a Gaussian RBF interpolates those movements
  // exactly at the points and fades away from them.
  struct Response {
    const char* soft;
    double ratio;
    Eigen::Vector3d bone_shift;
  };
  const Eigen::Vector3d pog_shift = mandible_shift(at(pre, "pogonion"));
  const Eigen::Vector3d b_shift = mandible_shift(b_point);
  const Eigen::Vector3d li_shift = mandible_shift(at(pre, "lower_incisor_edge"));
  const Eigen::Vector3d ui_shift = maxilla_shift(at(pre, "upper_incisor_edge"));
  const Eigen::Vector3d a_shift = maxilla_shift(at(pre, "A_point"));
  const std::vector<Response> responses = {{"soft_pogonion", r.soft_pogonion, pog_shift},
                                           {"soft_menton", r.soft_pogonion, mandible_shift(menton)},
                                           {"soft_B", r.soft_b, b_shift},
                                           {"labrale_inferius", r.lower_lip, li_shift},
                                           {"labrale_superius", r.upper_lip, ui_shift},
                                           {"subnasale", r.subnasale, a_shift},
                                           {"pronasale", r.pronasale, a_shift}};
  const int n = static_cast<int>(responses.size());
  Eigen::MatrixX3d centres(n, 3), targets(n, 3);
  for (int i = 0; i < n; ++i) {
    centres.row(i) = at(pre, responses[i].soft).transpose();
    const Eigen::Vector3d s = responses[i].bone_shift;
    targets.row(i) << 0.0, s.y(), responses[i].ratio * s.z();
  }
  const double inv2s2 = 1.0 / (2.0 * r.falloff_mm * r.falloff_mm);
  Eigen::MatrixXd K(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      K(i, j) = std::exp(-(centres.row(i) - centres.row(j)).squaredNorm() * inv2s2);
  const Eigen::MatrixX3d alpha = K.ldlt().solve(targets);
  for (Eigen::Index v = 0; v < pre.face.V.rows(); ++v) {
    Eigen::RowVector3d d = Eigen::RowVector3d::Zero();
    for (int i = 0; i < n; ++i)
      d += std::exp(-(pre.face.V.row(v) - centres.row(i)).squaredNorm() * inv2s2) * alpha.row(i);
    post.face.V.row(v) += d;
  }
  return post;
}

SurgeryPlan sample_plan(std::uint64_t seed, const Measurements& pre) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto range = [&](double a, double b) { return a + (b - a) * u(rng); };
  SurgeryPlan p;
  const double pick = u(rng);
  // The occlusion sets the sagittal movements, as in surgical planning: the mandible moves
  // relative to the maxilla by the overjet in excess of a class I incisor relation (2-3 mm), so
  // that the lower incisors end up behind the upper ones, not through them. Drawing the amounts
  // independently of the overjet had put 50-150 lower crown vertices inside the upper crowns.
  const double relative = pre.overjet_mm - range(2.0, 3.0);  // = bsso - lefort_advance
  switch (pre.skeletal_class) {
    case SkeletalClass::II:
      if (pick < 0.7) {
        p.bsso_mm = std::max(relative, 0.5);
      } else {
        p.lefort_advance_mm = range(2, 4);
        p.bsso_mm = std::max(relative, 0.5) + p.lefort_advance_mm;
      }
      if (u(rng) < 0.3) p.genioplasty_mm = range(2, 5);
      break;
    case SkeletalClass::III: {
      const double back = std::max(-relative, 1.0);  // the mandible's setback relative to the maxilla
      if (pick < 0.4) {
        p.bsso_mm = -back;
      } else if (pick < 0.7) {
        p.lefort_advance_mm = back;
      } else {
        p.lefort_advance_mm = range(0.3, 0.7) * back;
        p.bsso_mm = p.lefort_advance_mm - back;
      }
      break;
    }
    case SkeletalClass::I:
      if (pick < 0.5) {
        p.lefort_impaction_mm = range(2, 5);
      } else {
        p.genioplasty_mm = range(3, 6);
      }
      break;
  }
  p.bsso_mm = std::clamp(p.bsso_mm, -12.0, 12.0);
  p.lefort_advance_mm = std::clamp(p.lefort_advance_mm, -12.0, 12.0);
  return p;
}

}  // namespace sculptor::anatomy
