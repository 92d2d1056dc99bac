// Parameter validation and sampling (ranges and norms: docs/anatomy.md).
#include <random>

#include "anatomy/geometry.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::anatomy {

namespace {
void check_range(const char* field, double value, double lo, double hi) {
  SCULPTOR_CHECK(std::isfinite(value) && value >= lo && value <= hi, InvalidArgument,
                 "AnatomyParams: {} = {} is outside the accepted range [{}, {}]", field, value, lo,
                 hi);
}
}  // namespace

const char* to_string(SkeletalClass cls) {
  switch (cls) {
    case SkeletalClass::I: return "I";
    case SkeletalClass::II: return "II";
    case SkeletalClass::III: return "III";
  }
  return "?";
}
const char* to_string(Part part) {
  switch (part) {
    case Part::Mandible: return "mandible";
    case Part::Maxilla: return "maxilla";
    case Part::Face: return "face";
  }
  return "?";
}
SkeletalClass skeletal_class_of_anb(double anb) {
  return anb > 4.0 ? SkeletalClass::II : (anb < 0.0 ? SkeletalClass::III : SkeletalClass::I);
}

void SoftTissueThickness::validate() const {
  const std::pair<const char*, double> all[] = {
      {"soft_tissue.glabella", glabella},   {"soft_tissue.nasion", nasion},
      {"soft_tissue.mid_philtrum", mid_philtrum}, {"soft_tissue.labrale_superius", labrale_superius},
      {"soft_tissue.labrale_inferius", labrale_inferius}, {"soft_tissue.soft_b", soft_b},
      {"soft_tissue.pogonion", pogonion},   {"soft_tissue.menton", menton},
      {"soft_tissue.gonion", gonion},       {"soft_tissue.zygion", zygion},
      {"soft_tissue.buccal", buccal}};
  for (const auto& [name, v] : all) check_range(name, v, 2.0, 35.0);
}

void AnatomyParams::validate() const {
  check_range("sna_deg", sna_deg, 72, 92);
  check_range("snb_deg", snb_deg, 70, 90);
  check_range("anb (sna_deg - snb_deg)", sna_deg - snb_deg, -8, 12);
  check_range("gonial_angle_deg", gonial_angle_deg, 105, 145);
  check_range("ramus_height_mm", ramus_height_mm, 45, 75);
  check_range("bigonial_width_mm", bigonial_width_mm, 80, 110);
  check_range("bicondylar_width_mm", bicondylar_width_mm, 95, 130);
  SCULPTOR_CHECK(bicondylar_width_mm >= bigonial_width_mm + 2.0, InvalidArgument,
                 "AnatomyParams: bicondylar_width_mm = {} must exceed bigonial_width_mm = {} by 2 mm",
                 bicondylar_width_mm, bigonial_width_mm);
  check_range("mandibular_plane_deg", mandibular_plane_deg, 20, 45);
  check_range("upper_face_height_mm", upper_face_height_mm, 44, 62);
  check_range("upper_incisor_height_mm", upper_incisor_height_mm, 24, 35);
  check_range("chin_prominence_mm", chin_prominence_mm, 0, 8);
  check_range("arch_width_mm", arch_width_mm, 44, 64);
  check_range("overjet_mm", overjet_mm, -6, 12);
  check_range("overbite_mm", overbite_mm, -3, 6);
  check_range("asymmetry_mm", asymmetry_mm, -8, 8);
  check_range("nose_projection_mm", nose_projection_mm, 10, 26);
  soft_tissue.validate();
  check_range("face_identity_sd", face_identity_sd, 0, 3);
}

void AnatomyResolution::validate() const {
  SCULPTOR_CHECK(mandible_vertices >= 1500 && mandible_vertices <= 400000, InvalidArgument,
                 "AnatomyResolution: mandible_vertices = {}, expected 1500..400000", mandible_vertices);
  SCULPTOR_CHECK(maxilla_vertices >= 1500 && maxilla_vertices <= 400000, InvalidArgument,
                 "AnatomyResolution: maxilla_vertices = {}, expected 1500..400000", maxilla_vertices);
  SCULPTOR_CHECK(face_vertices >= 400 && face_vertices <= 400000, InvalidArgument,
                 "AnatomyResolution: face_vertices = {}, expected 400..400000", face_vertices);
}
void AnatomyOptions::validate() const {
  resolution.validate();
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "AnatomyOptions: threads = {}, expected >= 0",
                 threads);
}

AnatomyParams sample_params(std::uint64_t seed, SkeletalClass cls) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + static_cast<std::uint64_t>(cls));
  auto normal = [&](double mean, double sd, double lo, double hi) {
    std::normal_distribution<double> nd(mean, sd);
    return std::clamp(nd(rng), lo, hi);
  };
  AnatomyParams p;
  p.sna_deg = normal(82, 3, 76, 88);
  double anb = 0;
  switch (cls) {
    case SkeletalClass::I: anb = normal(2, 1.0, 0.5, 3.5); break;
    case SkeletalClass::II: anb = normal(6.5, 1.5, 4.7, 10); break;
    case SkeletalClass::III: anb = normal(-3, 1.5, -6, -0.7); break;
  }
  p.snb_deg = std::clamp(p.sna_deg - anb, 72.0, 88.0);
  p.sna_deg = p.snb_deg + anb;
  p.gonial_angle_deg = normal(cls == SkeletalClass::III ? 128 : 124, 4, 114, 136);
  p.ramus_height_mm = normal(58, 4, 49, 68);
  p.bigonial_width_mm = normal(96, 3.5, 86, 106);
  p.bicondylar_width_mm = std::max(p.bigonial_width_mm + 6, normal(112, 4.5, 100, 122));
  p.mandibular_plane_deg = normal(32, 4, 24, 41);
  p.upper_face_height_mm = normal(52, 2.5, 46, 58);
  p.upper_incisor_height_mm = normal(29, 2, 25, 33);
  p.chin_prominence_mm = normal(cls == SkeletalClass::III ? 4 : 3, 1.2, 0.5, 7);
  p.arch_width_mm = normal(54, 2.5, 48, 60);
  // Overjet follows the sagittal jaw relation (dentoalveolar compensation is partial).
  p.overjet_mm = std::clamp(2.5 + 0.9 * (anb - 2.0) + normal(0, 0.7, -2, 2), -5.0, 10.0);
  // A vertical overlap of the incisors needs the horizontal room for it: with our crown shapes
  // the lower incisors run into the upper ones when the overbite exceeds the overjet (measured on
  // a grid of both, tests/anatomy), so the overbite is capped there; a small or reverse overjet
  // then comes with an edge-to-edge or open bite, as is common in class III.
  p.overbite_mm = std::min(normal(cls == SkeletalClass::III ? 1.0 : 2.5, 1.0, -1, 5),
                           std::max(p.overjet_mm, 0.0));
  p.asymmetry_mm = normal(0, 0.8, -3, 3);
  p.nose_projection_mm = normal(17, 2, 12, 22);
  SoftTissueThickness& t = p.soft_tissue;
  auto vary = [&](double mean, double sd) { return normal(mean, sd, 0.5 * mean, 1.6 * mean); };
  t.glabella = vary(5.5, 1.0);
  t.nasion = vary(6.0, 1.0);
  t.mid_philtrum = vary(11.0, 1.8);
  t.labrale_superius = vary(12.0, 2.0);
  t.labrale_inferius = vary(13.0, 2.0);
  t.soft_b = vary(11.0, 1.5);
  t.pogonion = vary(11.0, 2.0);
  t.menton = vary(7.0, 1.5);
  t.gonion = vary(15.0, 3.0);
  t.zygion = vary(6.0, 1.3);
  t.buccal = vary(18.0, 3.0);
  // Not drawn from rng: the draws above stay what they were before identities existed.
  p.face_identity_seed = seed * 0xD1B54A32D192ED03ull + 1;
  p.validate();
  return p;
}

AnatomyParams sample_params(std::uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0xC1A55ull);
  const double u = std::uniform_real_distribution<double>(0, 1)(rng);
  return sample_params(seed, u < 0.6 ? SkeletalClass::I : (u < 0.9 ? SkeletalClass::II : SkeletalClass::III));
}

}  // namespace sculptor::anatomy
