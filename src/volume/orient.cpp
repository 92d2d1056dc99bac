// Orientation from anatomy (orient.hpp).
#include "sculptor/volume/orient.hpp"

#include <fmt/format.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

#include "sculptor/core/error.hpp"
#include "volume/masks.hpp"

namespace sculptor::volume {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* kPositive[3] = {"L", "S", "A"};
const char* kNegative[3] = {"R", "I", "P"};

// A mask on a coarse grid: block means of the CT.
struct Coarse {
  detail::Grid g;
  Eigen::Vector3i factor;
  Eigen::Vector3d spacing_mm;
  std::vector<std::uint8_t> head, bone;
};

Coarse coarse_masks(const VolumeI16& ct, double voxel_mm, double skin_iso, double bone_iso) {
  const detail::Blocks b = detail::block_sums(ct, voxel_mm, bone_iso);
  Coarse c;
  c.g = b.g;
  c.factor = b.factor;
  c.spacing_mm = ct.spacing_mm.cwiseProduct(b.factor.cast<double>());
  c.head.assign(c.g.n(), 0);
  c.bone.assign(c.g.n(), 0);
  for (std::size_t q = 0; q < c.g.n(); ++q) {
    c.head[q] = b.mean_at_least(q, skin_iso);
    c.bone[q] = b.above[q] >= 0.2f * b.count[q];  // thin plates at 2 mm blocks
  }
  // The head is the largest piece of tissue; bone outside it (head rests, tables) is not anatomy.
  detail::keep_largest_component(c.g, c.head);
  std::vector<std::uint8_t> solid = c.head;
  detail::fill_holes(c.g, solid, [](int, const std::vector<int>&) { return true; });
  for (std::size_t q = 0; q < c.g.n(); ++q) c.bone[q] = c.bone[q] && solid[q];
  return c;
}

// Best mirror overlap of a mask reflected along `axis` about a plane searched near the mask's
// centroid (the share of mask voxels whose mirror image is in the mask); plane in coarse voxels.
double mirror_dice(const detail::Grid& g, const std::vector<std::uint8_t>& m, int axis, double* plane) {
  std::vector<Eigen::Vector3i> voxels;
  double centroid = 0;
  for (std::size_t p = 0; p < g.n(); ++p)
    if (m[p]) voxels.push_back(g.ijk(p)), centroid += voxels.back()(axis);
  if (voxels.empty()) return 0;
  centroid /= static_cast<double>(voxels.size());
  double best = 0;
  for (int step = -16; step <= 16; ++step) {
    const int twice_c = static_cast<int>(std::lround(2 * centroid)) + step;  // half-voxel positions
    std::size_t overlap = 0;
    for (Eigen::Vector3i v : voxels) {
      v(axis) = twice_c - v(axis);
      if (v(axis) >= 0 && v(axis) < g.dims(axis)) overlap += m[g.idx(v.x(), v.y(), v.z())];
    }
    const double share = static_cast<double>(overlap) / static_cast<double>(voxels.size());
    if (share > best) {
      best = share;
      if (plane) *plane = 0.5 * twice_c;
    }
  }
  return best;
}

// Skin profile along the mid-sagittal band: for each slice along axis s, the farthest head voxel
// along +a (side +1) or -a (side -1), in mm; NaN where the band holds no head.
std::vector<double> profile(const VolumeI16& ct, const Coarse& c, int s, int a, int l, double plane_l,
                            double band_mm, double skin_iso, int side) {
  std::vector<double> out(static_cast<std::size_t>(ct.dims(s)), kNaN);
  const double centre = plane_l * c.factor(l) + 0.5 * (c.factor(l) - 1);  // full-resolution index
  const int l0 = std::max(0, static_cast<int>(std::floor(centre - band_mm / ct.spacing_mm(l))));
  const int l1 = std::min(ct.dims(l) - 1, static_cast<int>(std::ceil(centre + band_mm / ct.spacing_mm(l))));
  for (int is = 0; is < ct.dims(s); ++is) {
    double best = kNaN;
    for (int il = l0; il <= l1; ++il)
      for (int t = 0; t < ct.dims(a); ++t) {
        const int ia = side > 0 ? ct.dims(a) - 1 - t : t;
        Eigen::Vector3i v;
        v(s) = is;
        v(a) = ia;
        v(l) = il;
        if (ct.at(v.x(), v.y(), v.z()) < skin_iso) continue;
        if (!c.head[c.g.idx(v.x() / c.factor.x(), v.y() / c.factor.y(), v.z() / c.factor.z())]) continue;
        const double mm = side * ia * ct.spacing_mm(a);
        if (!(mm <= best)) best = mm;
        break;
      }
    out[static_cast<std::size_t>(is)] = best;
  }
  return out;
}

struct Tip {
  double protrusion = 0;        // min retreat on both sides of the tip (mm)
  double retreat_up = kNaN;     // toward increasing slice index
  double retreat_down = kNaN;   // toward decreasing slice index
};

Tip tip_of(const std::vector<double>& prof, int step) {
  Tip t;
  int best = -1;
  for (int i = 0; i < static_cast<int>(prof.size()); ++i)
    if (!std::isnan(prof[i]) && (best < 0 || prof[i] > prof[best])) best = i;
  if (best < 0) return t;
  auto at = [&](int i) { return i >= 0 && i < static_cast<int>(prof.size()) ? prof[i] : kNaN; };
  t.retreat_up = prof[best] - at(best + step);
  t.retreat_down = prof[best] - at(best - step);
  t.protrusion = std::isnan(t.retreat_up) || std::isnan(t.retreat_down) ? 0.0 : std::min(t.retreat_up, t.retreat_down);
  return t;
}

Eigen::Matrix3d signed_permutation(const Eigen::Vector3i& axis, const Eigen::Vector3i& sign) {
  Eigen::Matrix3d p = Eigen::Matrix3d::Zero();
  for (int m = 0; m < 3; ++m) p(m, axis(m)) = sign(m);
  return p;
}

}  // namespace

void OrientOptions::validate() const {
  SCULPTOR_CHECK(coarse_voxel_mm > 0 && nose_step_mm > 0 && band_mm > 0 && min_protrusion_mm >= 0 &&
                     min_superior_score >= 0,
                 InvalidArgument, "OrientOptions: sizes must be > 0 and thresholds >= 0");
}

std::string OrientationReport::axes_string(bool anatomy) const {
  const Eigen::Vector3i& ax = anatomy ? anatomy_axis : header_axis;
  const Eigen::Vector3i& sg = anatomy ? anatomy_sign : header_sign;
  std::string s;
  for (int voxel = 0; voxel < 3; ++voxel)
    for (int m = 0; m < 3; ++m)
      if (ax(m) == voxel) s += fmt::format("{}{}={}", s.empty() ? "" : " ", "ijk"[voxel], sg(m) > 0 ? kPositive[m] : kNegative[m]);
  return s;
}

OrientationReport orient_from_anatomy(VolumeI16& ct, double skin_iso, double bone_iso, const OrientOptions& o) {
  o.validate();
  OrientationReport r;
  for (int m = 0; m < 3; ++m) {
    Eigen::Index a = 0;
    ct.direction.row(m).cwiseAbs().maxCoeff(&a);
    r.header_axis(m) = static_cast<int>(a);
    r.header_sign(m) = ct.direction(m, a) > 0 ? 1 : -1;
  }
  r.anatomy_axis = r.header_axis;
  r.anatomy_sign = r.header_sign;
  if (r.header_axis(0) == r.header_axis(1) || r.header_axis(1) == r.header_axis(2) || r.header_axis(0) == r.header_axis(2)) {
    r.evidence.push_back("header direction is oblique (no voxel axis nearest to each body axis): header kept");
    return r;
  }
  const Coarse c = coarse_masks(ct, o.coarse_voxel_mm, skin_iso, bone_iso);
  const int s = r.header_axis(1);  // along the body, as the header says (orient.hpp)
  const int u = (s + 1) % 3, v = (s + 2) % 3;

  // Left/right: the mirror axis.
  double plane_u = 0, plane_v = 0, pu_bone = 0, pv_bone = 0;
  const double du = mirror_dice(c.g, c.head, u, &plane_u) + mirror_dice(c.g, c.bone, u, &pu_bone);
  const double dv = mirror_dice(c.g, c.head, v, &plane_v) + mirror_dice(c.g, c.bone, v, &pv_bone);
  int l = r.header_axis(0);
  if (std::abs(du - dv) >= 0.05) {
    l = du > dv ? u : v;
    r.left_right_decided = true;
  }
  const int a = l == u ? v : u;
  r.symmetry_dice_lr = 0.5 * (l == u ? du : dv);
  r.symmetry_dice_ap = 0.5 * (l == u ? dv : du);
  const double plane_l = l == u ? plane_u : plane_v;
  r.evidence.push_back(fmt::format("mirror overlap of skin + bone masks: {}-axis {:.3f}, {}-axis {:.3f} -> left/right is {} ({})",
                                   "ijk"[u], 0.5 * du, "ijk"[v], 0.5 * dv, "ijk"[l],
                                   r.left_right_decided ? "decided" : "too close; header's"));

  // Anterior: the nose's protrusion on the mid-sagittal skin profile.
  const int step = std::max(1, static_cast<int>(std::lround(o.nose_step_mm / ct.spacing_mm(s))));
  const std::vector<double> plus = profile(ct, c, s, a, l, plane_l, o.band_mm, skin_iso, 1);
  const std::vector<double> minus = profile(ct, c, s, a, l, plane_l, o.band_mm, skin_iso, -1);
  const Tip tp = tip_of(plus, step), tm = tip_of(minus, step);
  r.protrusion_front_mm = std::max(tp.protrusion, tm.protrusion);
  r.protrusion_back_mm = std::min(tp.protrusion, tm.protrusion);
  // The jaws and the facial skeleton lie in front of the head's centre (the cranium, where in
  // view, is about centred on it): the bone's centroid along the axis, from the head's.
  double head_c = 0, head_n = 0, bone_c = 0, bone_n = 0;
  for (std::size_t p = 0; p < c.g.n(); ++p) {
    const double x = c.g.ijk(p)(a) * c.spacing_mm(a);
    if (c.head[p]) head_c += x, head_n += 1;
    if (c.bone[p]) bone_c += x, bone_n += 1;
  }
  r.bone_forward_mm = head_n > 0 && bone_n > 0 ? bone_c / bone_n - head_c / head_n : 0.0;
  int anterior_sign = 0;  // along increasing index of axis a
  if (std::abs(tp.protrusion - tm.protrusion) >= o.min_protrusion_mm) anterior_sign = tp.protrusion > tm.protrusion ? 1 : -1;
  r.anterior_decided = anterior_sign != 0;
  r.evidence.push_back(fmt::format("skin profile protrusion within {:.0f} mm of its tip: +{} {:.1f} mm, -{} {:.1f} mm; bone "
                                   "centroid {:+.1f} mm along +{} from the head's -> {}",
                                   o.nose_step_mm, "ijk"[a], tp.protrusion, "ijk"[a], tm.protrusion, r.bone_forward_mm, "ijk"[a],
                                   anterior_sign ? fmt::format("anterior is {}{} (the nose)", anterior_sign > 0 ? "+" : "-", "ijk"[a])
                                                 : std::string("no decision")));

  // Superior: the nose points down; the cranium above; the neck leaving the grid at the bottom.
  if (anterior_sign) {
    const Tip& nose = anterior_sign > 0 ? tp : tm;
    if (!std::isnan(nose.retreat_up) && !std::isnan(nose.retreat_down)) r.nose_down_mm = nose.retreat_down - nose.retreat_up;
  }
  {
    std::vector<double> bone_area(c.g.dims(s), 0.0), brain_area(c.g.dims(s), 0.0), head_area(c.g.dims(s), 0.0);
    std::vector<std::uint8_t> closed = c.bone;
    detail::morph(c.g, closed, 1, true);
    std::vector<std::uint8_t> filled = closed;
    detail::fill_holes_2d(c.g, filled, s, 1);
    double head_lo = 1e300, head_hi = -1e300;
    for (std::size_t p = 0; p < c.g.n(); ++p) {
      const int is = c.g.ijk(p)(s);
      if (c.bone[p]) bone_area[is] += 1;
      if (filled[p] && !closed[p] && c.head[p]) brain_area[is] += 1;
      if (c.head[p]) head_area[is] += 1, head_lo = std::min<double>(head_lo, is), head_hi = std::max<double>(head_hi, is);
    }
    double sb = 0, nb = 0, se = 0, ne = 0;
    for (int is = 0; is < c.g.dims(s); ++is) sb += is * bone_area[is], nb += bone_area[is], se += is * brain_area[is], ne += brain_area[is];
    const double voxel_ml = c.spacing_mm.prod() / 1000.0;
    if (ne * voxel_ml >= 150.0 && nb > 0 && head_hi > head_lo)
      r.cranium_cue = (se / ne - sb / nb) / (head_hi - head_lo);
    const double a0 = head_area.front(), a1 = head_area.back();
    const double slice_mm2 = c.spacing_mm.prod() / c.spacing_mm(s);
    if (std::max(a0, a1) * slice_mm2 >= 2000.0) r.neck_cue = (a0 - a1) / std::max(a0, a1);
    r.evidence.push_back(fmt::format("enclosed by bone (a cranium): {:.0f} ml, centroid {:+.3f} of the head's extent along +{} from "
                                     "the bone's; head cut by the grid: {:.0f} mm^2 at {}=0, {:.0f} mm^2 at the last {}",
                                     ne * voxel_ml, r.cranium_cue, "ijk"[s], a0 * slice_mm2, "ijk"[s], a1 * slice_mm2, "ijk"[s]));
  }
  r.superior_score = r.nose_down_mm / 4.0 + 10.0 * r.cranium_cue + r.neck_cue;
  int superior_sign = 0;
  // Where the grid cuts the head is not anatomy: the neck cue only tips a decision that the nose or
  // the cranium supports (a jaws-only view cut through the midface has a large cut at its top).
  const double anatomical = std::abs(r.nose_down_mm / 4.0) + std::abs(10.0 * r.cranium_cue);
  if (std::abs(r.superior_score) >= o.min_superior_score && anatomical >= o.min_superior_score)
    superior_sign = r.superior_score > 0 ? 1 : -1;
  r.superior_decided = superior_sign != 0;
  r.evidence.push_back(fmt::format("nose below minus above its tip {:+.1f} mm; superior score {:+.2f} (nose/4 + 10 cranium + neck) -> {}",
                                   r.nose_down_mm, r.superior_score,
                                   superior_sign ? fmt::format("superior is {}{}", superior_sign > 0 ? "+" : "-", "ijk"[s])
                                                 : std::string("no decision")));

  // The anatomy's frame; undecided signs stay the header's where the axis is the header's.
  r.anatomy_axis = Eigen::Vector3i(l, s, a);
  r.anatomy_sign(1) = superior_sign ? superior_sign : r.header_sign(1);
  bool usable = true;
  if (anterior_sign) r.anatomy_sign(2) = anterior_sign;
  else if (a == r.header_axis(2)) r.anatomy_sign(2) = r.header_sign(2);
  else usable = false;
  r.anatomy_sign(0) = 1;
  const Eigen::Matrix3d p_header = signed_permutation(r.header_axis, r.header_sign);
  if (signed_permutation(r.anatomy_axis, r.anatomy_sign).determinant() * p_header.determinant() < 0) r.anatomy_sign(0) = -1;
  if (!usable) {
    r.evidence.push_back("left/right differs from the header's but anterior is undecided: header kept");
    r.anatomy_axis = r.header_axis;
    r.anatomy_sign = r.header_sign;
  }
  r.header_agrees = r.anatomy_axis == r.header_axis && r.anatomy_sign == r.header_sign;
  if (!r.header_agrees) {
    const Eigen::Matrix3d p_anatomy = signed_permutation(r.anatomy_axis, r.anatomy_sign);
    r.world_rotation = p_anatomy * p_header.transpose();
    const Eigen::Vector3d centre = ct.world(0.5 * (ct.dims.x() - 1), 0.5 * (ct.dims.y() - 1), 0.5 * (ct.dims.z() - 1));
    ct.direction = r.world_rotation * ct.direction;
    ct.origin_mm = r.world_rotation * (ct.origin_mm - centre) + centre;
    r.evidence.push_back(fmt::format("header {} -> anatomy {} (handedness kept from the header)", r.axes_string(false), r.axes_string(true)));
  }
  return r;
}

}  // namespace sculptor::volume
