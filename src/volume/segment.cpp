// CT segmentation: bone and skin masks, jaw separation, surfaces (segment.hpp for the steps).
//
// The mask operations (hysteresis by component, hole filling, 6-connected labelling, a seeded
// watershed with a bucket queue) are written here on plain uint8/int32 arrays rather than with
// ITK filters: each is a few lines of textbook flood fill, they run on a crop around the bone,
// and keeping ITK out of this file keeps the build on 2 cores short (ITK's templated filters
// take minutes per translation unit). The exact distance transform is
// anatomy::inside_depth_mm; the surfaces are VTK (surface.cpp).
#include "sculptor/volume/segment.hpp"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <map>
#include <numeric>

#include "sculptor/anatomy/ct_synthesis.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/volume/surface.hpp"
#include "volume/masks.hpp"

namespace sculptor::volume {
namespace {

using Clock = std::chrono::steady_clock;
using detail::Grid;
using detail::fill_holes;
using detail::fill_holes_2d;
using detail::grow_by_steps;
using detail::label_components;
using detail::morph;

struct Peaks {
  double air, soft, cortical, otsu;
};

Peaks histogram_peaks(const std::vector<std::int16_t>& v, std::vector<std::string>& warnings) {
  constexpr int lo = -1024, hi = 3071, nb = hi - lo + 1;
  std::vector<double> h(nb, 0.0);
  for (std::int16_t x : v) h[std::clamp<int>(x, lo, hi) - lo] += 1;
  // Smoothed copy for modes (Gaussian, sigma 8 HU).
  std::vector<double> s(nb, 0.0);
  for (int b = 0; b < nb; ++b) {
    if (h[b] == 0) continue;
    for (int t = -24; t <= 24; ++t)
      if (b + t >= 0 && b + t < nb) s[b + t] += h[b] * std::exp(-0.5 * t * t / 64.0);
  }
  auto mode = [&](double a, double b) {
    const int ia = std::clamp(static_cast<int>(a) - lo, 0, nb - 1);
    const int ib = std::clamp(static_cast<int>(b) - lo, 0, nb - 1);
    int best = ia;
    for (int i = ia; i <= ib; ++i)
      if (s[i] > s[best]) best = i;
    return std::pair<double, double>(best + lo, s[best]);
  };
  Peaks p{};
  const auto [air, air_count] = mode(-1024, -600);
  p.air = air_count > 0 ? air : -1000.0;
  if (air_count <= 0) warnings.push_back("no air in the volume (cropped inside the head?); air taken as -1000 HU");
  p.soft = mode(-250, 250).first;
  // Otsu above soft tissue (+150 HU: above its noise and fat/muscle spread).
  const int o0 = static_cast<int>(p.soft) + 150 - lo;
  double total = 0, sum = 0;
  for (int b = o0; b < nb; ++b) total += h[b], sum += h[b] * b;
  if (total < 1) {
    p.otsu = p.cortical = NAN;
    return p;
  }
  double w0 = 0, s0 = 0, best = -1;
  int tb = o0;
  for (int b = o0; b < nb; ++b) {
    w0 += h[b];
    s0 += h[b] * b;
    const double w1 = total - w0;
    if (w0 <= 0 || w1 <= 0) continue;
    const double m0 = s0 / w0, m1 = (sum - s0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) best = between, tb = b;
  }
  p.otsu = tb + lo + 0.5;
  // Cortical peak: the mode of the upper Otsu class below enamel/metal.
  p.cortical = mode(p.otsu, std::min(2400.0, p.soft + 2200)).first;
  return p;
}

}  // namespace

nlohmann::json SegmentReport::to_json() const {
  nlohmann::json j;
  j["histogram"] = {{"air_peak_hu", air_peak_hu}, {"soft_tissue_peak_hu", soft_peak_hu},
                    {"cortical_peak_hu", cortical_peak_hu}};
  j["thresholds"] = {{"bone_otsu_hu", bone_threshold_hu}, {"bone_iso_hu", bone_iso_hu},
                     {"skin_iso_hu", skin_iso_hu}};
  j["volumes_ml"] = {{"mandible", mandible_ml}, {"maxilla", maxilla_ml}, {"cranium", cranium_ml},
                     {"head", head_ml}, {"removed_bone", removed_ml}, {"objects_outside_head", objects_removed_ml}};
  j["vertices"] = {{"mandible", mandible_vertices}, {"maxilla", maxilla_vertices},
                   {"cranium", cranium_vertices}, {"face", face_vertices}};
  j["seeds"] = seeds;
  nlohmann::json t = nlohmann::json::array();
  double total = 0;
  for (const auto& [name, s] : timings_s) {
    t.push_back({{"step", name}, {"seconds", s}});
    total += s;
  }
  j["timings"] = t;
  j["total_seconds"] = total;
  j["warnings"] = warnings;
  if (!intensity.is_null()) j["intensity"] = intensity;
  if (!orientation.is_null()) j["orientation"] = orientation;
  if (!model_fit.is_null()) j["model_fit"] = model_fit;
  return j;
}

Segmentation segment_ct(const VolumeI16& ct_in, const SegmentOptions& o) {
  SCULPTOR_CHECK(ct_in.dims.minCoeff() > 0 && ct_in.voxels.size() == ct_in.num_voxels(),
                 InvalidArgument, "segment_ct: empty volume ({}x{}x{})", ct_in.dims.x(),
                 ct_in.dims.y(), ct_in.dims.z());
  SCULPTOR_CHECK(o.min_component_ml >= 0 && o.attach_mm >= 0 && o.smoothing_iterations >= 0,
                 InvalidArgument, "SegmentOptions: min_component_ml, attach_mm, smoothing_iterations must be >= 0");
  const int threads = o.threads > 0 ? o.threads : omp_get_max_threads();
  Segmentation out;
  SegmentReport& rep = out.report;
  Clock::time_point t0 = Clock::now();
  std::string step;
  auto begin = [&](const std::string& next) {
    const Clock::time_point now = Clock::now();
    if (!step.empty()) rep.timings_s.emplace_back(step, std::chrono::duration<double>(now - t0).count());
    t0 = now;
    step = next;
    if (!next.empty()) {
      spdlog::debug("ct segment: {}", next);
      if (o.progress) o.progress(next);
    }
  };

  // --- 1. histogram ---------------------------------------------------------------------
  begin("histogram");
  IntensityCalibration cal;
  if (o.calibrate) {
    cal = calibrate_intensity(ct_in, o.calibration);
  } else {
    const auto [mn, mx] = std::minmax_element(ct_in.voxels.begin(), ct_in.voxels.end());
    SCULPTOR_CHECK(*mn != *mx, NumericalError, "segment_ct: the volume is constant ({} HU): nothing to segment", *mn);
  }
  VolumeI16 ct = o.calibrate ? apply_calibration(ct_in, cal) : ct_in;
  if (o.calibrate) {
    rep.intensity = {{"encoding", to_string(cal.encoding)}, {"slope", cal.slope}, {"intercept", cal.intercept},
                     {"stored_range", {cal.min_stored, cal.max_stored}}, {"distinct_values", cal.distinct_values},
                     {"air_stored", cal.air_stored}, {"soft_tissue_stored", cal.soft_stored},
                     {"bone_stored", cal.bone_stored}, {"air_clipped", cal.air_clipped},
                     {"bone_saturated", cal.bone_saturated}, {"padding", cal.has_padding}, {"reasons", cal.reasons}};
    if (cal.encoding != IntensityEncoding::Hounsfield || cal.bone_saturated)
      rep.warnings.push_back(fmt::format("intensities: {}{} (HU = {:.4g} * stored {:+.1f}); report.json 'intensity' says why",
                                         to_string(cal.encoding), cal.bone_saturated ? ", bone saturated" : "", cal.slope,
                                         cal.intercept));
  }
  const Grid full{ct.dims};
  std::vector<std::string> peak_warnings;  // superseded by the calibration's levels when it ran
  Peaks pk = histogram_peaks(ct.voxels, peak_warnings);
  if (!o.calibrate) rep.warnings.insert(rep.warnings.end(), peak_warnings.begin(), peak_warnings.end());
  if (o.calibrate) {
    // The calibration's levels hold where the histogram's fixed HU ranges do not (clipped air,
    // saturated bone): all bone at one saturated value leaves no cortical mode or Otsu class.
    pk.air = cal.to_hu(cal.air_stored);
    pk.soft = cal.to_hu(cal.soft_stored);
    if (cal.bone_saturated) {
      const double step = cal.slope * (cal.max_stored - cal.min_stored) / std::max(1, cal.distinct_values - 1);
      pk.cortical = cal.to_hu(cal.max_stored);
      pk.otsu = pk.cortical - 0.75 * step;
    }
  }
  rep.air_peak_hu = pk.air;
  rep.soft_peak_hu = pk.soft;
  rep.cortical_peak_hu = pk.cortical;
  rep.skin_iso_hu = o.skin_iso_hu != 0 ? o.skin_iso_hu : 0.5 * (pk.air + pk.soft);
  rep.bone_iso_hu = o.bone_iso_hu != 0 ? o.bone_iso_hu
                    : cal.bone_saturated ? pk.otsu  // the edge is above the window: the last level below saturation
                                         : 0.5 * (pk.soft + pk.cortical);
  rep.bone_threshold_hu = o.bone_threshold_hu != 0 ? o.bone_threshold_hu : std::max(pk.otsu, rep.bone_iso_hu);
  {
    std::size_t tissue = 0;
    for (std::int16_t x : ct.voxels) tissue += x >= rep.skin_iso_hu;
    SCULPTOR_CHECK(tissue > 0, NumericalError, "segment_ct: no tissue above {:.0f} HU (an empty, all-air volume)", rep.skin_iso_hu);
  }
  SCULPTOR_CHECK(std::isfinite(rep.bone_iso_hu) && std::isfinite(rep.bone_threshold_hu), NumericalError,
                 "segment_ct: no voxels above soft tissue ({:.0f} HU): no bone in the volume", pk.soft);
  if (o.orient_from_anatomy) {
    const OrientationReport orient = orient_from_anatomy(ct, rep.skin_iso_hu, rep.bone_iso_hu, o.orientation);
    rep.orientation = {{"header", orient.axes_string(false)}, {"anatomy", orient.axes_string(true)},
                       {"header_agrees", orient.header_agrees}, {"left_right_decided", orient.left_right_decided},
                       {"anterior_decided", orient.anterior_decided}, {"superior_decided", orient.superior_decided},
                       {"symmetry_lr", orient.symmetry_dice_lr}, {"symmetry_ap", orient.symmetry_dice_ap},
                       {"protrusion_front_mm", orient.protrusion_front_mm}, {"protrusion_back_mm", orient.protrusion_back_mm},
                       {"nose_down_mm", orient.nose_down_mm}, {"cranium_cue", orient.cranium_cue},
                       {"neck_cue", orient.neck_cue}, {"superior_score", orient.superior_score},
                       {"evidence", orient.evidence}};
    if (!orient.header_agrees)
      rep.warnings.push_back(fmt::format("orientation: the header says {}, the anatomy {}; the anatomy's is used "
                                         "(report.json 'orientation' lists the cues; --orientation header keeps the header's)",
                                         orient.axes_string(false), orient.axes_string(true)));
  }
  const double voxel_ml = ct.spacing_mm.prod() / 1000.0;
  const double min_spacing = ct.spacing_mm.minCoeff();

  // --- 2. bone mask on a crop around the bone ---------------------------------------------
  begin("head region");
  // Head rests, tables and masks against the head are cut off at their narrow contacts; bone and
  // skin are looked for inside the head only.
  const std::vector<std::uint8_t> head = o.remove_objects ? detail::head_region(ct, rep.skin_iso_hu, 2.0, 4.0, 40.0, &rep.objects_removed_ml)
                                                          : std::vector<std::uint8_t>(full.n(), 1);
  if (rep.objects_removed_ml > 1.0)
    rep.warnings.push_back(fmt::format("{:.0f} ml of tissue-dense material outside the head removed (head rest, table, mask?)",
                                       rep.objects_removed_ml));
  begin("bone mask");
  Eigen::Vector3i lo = ct.dims, hi = Eigen::Vector3i::Constant(-1);
  for (int k = 0; k < ct.dims.z(); ++k)
    for (int j = 0; j < ct.dims.y(); ++j)
      for (int i = 0; i < ct.dims.x(); ++i)
        if (ct.voxels[full.idx(i, j, k)] >= rep.bone_threshold_hu && head[full.idx(i, j, k)]) {
          lo = lo.cwiseMin(Eigen::Vector3i(i, j, k));
          hi = hi.cwiseMax(Eigen::Vector3i(i, j, k));
        }
  SCULPTOR_CHECK(hi.x() >= 0, NumericalError, "segment_ct: no voxel reaches the bone threshold {:.0f} HU: no bone in the volume",
                 rep.bone_threshold_hu);
  const Eigen::Vector3i pad = Eigen::Vector3i::Constant(4);
  lo = (lo - pad).cwiseMax(Eigen::Vector3i::Zero());
  hi = (hi + pad).cwiseMin(ct.dims - Eigen::Vector3i::Ones());
  const Grid g{hi - lo + Eigen::Vector3i::Ones()};
  auto to_full = [&](std::size_t p) {
    const Eigen::Vector3i c = g.ijk(p) + lo;
    return full.idx(c.x(), c.y(), c.z());
  };
  std::vector<std::int16_t> hu(g.n());
  for (std::size_t p = 0; p < g.n(); ++p) hu[p] = ct.voxels[to_full(p)];
  std::vector<std::uint8_t> mask(g.n());
  for (std::size_t p = 0; p < g.n(); ++p) mask[p] = hu[p] >= rep.bone_iso_hu && head[to_full(p)];
  std::vector<int> comp;
  std::vector<std::size_t> sizes;
  {  // hysteresis: keep components with a voxel above the Otsu threshold
    const int n = label_components(g, mask, 1, comp, sizes);
    std::vector<bool> strong(static_cast<std::size_t>(n) + 1, false);
    for (std::size_t p = 0; p < g.n(); ++p)
      if (comp[p] && hu[p] >= rep.bone_threshold_hu) strong[comp[p]] = true;
    for (std::size_t p = 0; p < g.n(); ++p) mask[p] = comp[p] && strong[comp[p]];
  }
  begin("marrow filling");
  std::vector<std::uint8_t> threshold_mask = mask;
  {  // holes of the closed mask brighter than soft tissue are marrow
    std::vector<std::uint8_t> closed = mask;
    morph(g, closed, 1, true);
    morph(g, closed, 1, false);
    const double marrow_min = pk.soft + 0.25 * (rep.bone_iso_hu - pk.soft);
    std::vector<std::uint8_t> before = closed;
    fill_holes(g, closed, [&](int, const std::vector<int>&) { return true; });
    // Candidates: the filled holes, and the voxels the closing added deep inside the closed mask
    // (not within a voxel of its outside: thin cancellous layers, e.g. of the palate, that the
    // closing itself shut; they are not holes of `closed`, and leaving them out of the mask left
    // closed inner surfaces 1.5 mm under the cortex). Crevices the closing bridged at the outer
    // surface stay out. Each candidate piece is accepted by its mean value (air sinuses and
    // soft-tissue cavities stay out).
    std::vector<std::uint8_t> deep = closed;
    morph(g, deep, 1, false);
    std::vector<std::uint8_t> hole(g.n());
    for (std::size_t p = 0; p < g.n(); ++p) hole[p] = !mask[p] && ((closed[p] && !before[p]) || deep[p]);
    std::vector<int> hl;
    std::vector<std::size_t> hs;
    const int nh = label_components(g, hole, 1, hl, hs);
    std::vector<double> mean(static_cast<std::size_t>(nh) + 1, 0.0);
    for (std::size_t p = 0; p < g.n(); ++p)
      if (hl[p]) mean[hl[p]] += hu[p];
    for (int c = 1; c <= nh; ++c) mean[c] /= static_cast<double>(hs[c]);
    for (std::size_t p = 0; p < g.n(); ++p)
      if (hl[p] && mean[hl[p]] >= marrow_min) mask[p] = 1;
  }

  // --- 3. components, seeds, watershed ----------------------------------------------------
  begin("jaw separation");
  const int ncomp = label_components(g, mask, 1, comp, sizes);
  const std::size_t min_voxels = static_cast<std::size_t>(o.min_component_ml / voxel_ml);
  std::vector<std::uint8_t> core(g.n(), 0);
  for (std::size_t p = 0; p < g.n(); ++p) core[p] = comp[p] && sizes[comp[p]] >= std::max<std::size_t>(min_voxels, 1);
  VolumeU8 core_vol;
  core_vol.dims = g.dims;
  core_vol.spacing_mm = ct.spacing_mm;
  core_vol.voxels = core;
  const VolumeF depth = anatomy::inside_depth_mm(core_vol, threads);
  VolumeI16 sub;  // geometry of the crop in the model frame
  sub.dims = g.dims;
  sub.spacing_mm = ct.spacing_mm;
  sub.direction = ct.direction;
  sub.origin_mm = ct.world(lo.x(), lo.y(), lo.z());
  auto world = [&](std::size_t p) {
    const Eigen::Vector3i c = g.ijk(p);
    return sub.world(c.x(), c.y(), c.z());
  };
  constexpr std::uint8_t kMax = static_cast<std::uint8_t>(CtLabel::Maxilla);
  constexpr std::uint8_t kMand = static_cast<std::uint8_t>(CtLabel::Mandible);
  constexpr std::uint8_t kRemoved = static_cast<std::uint8_t>(CtLabel::Removed);
  constexpr std::uint8_t kCranium = static_cast<std::uint8_t>(CtLabel::Cranium);
  constexpr std::uint8_t kSpine = 7;
  std::vector<std::uint8_t> lab(g.n(), 0);
  std::vector<std::size_t> seeds_max, seeds_mand, seeds_spine;
  Eigen::AlignedBox3d box;
  for (std::size_t p = 0; p < g.n(); ++p)
    if (core[p]) box.extend(world(p));
  SCULPTOR_CHECK(!box.isEmpty(), NumericalError,
                 "segment_ct: no bone piece reaches {:.2f} ml (only fragments above {:.0f} HU)",
                 o.min_component_ml, rep.bone_iso_hu);
  bool from_landmarks = false;
  if (o.landmarks && o.separate_jaws) {
    static const std::vector<std::string> mand_names = {"menton", "pogonion", "gnathion", "B_point", "infradentale", "Me", "Pog", "Gn", "B", "gonion_left", "gonion_right", "condylion_left", "condylion_right", "coronoid_tip_left", "coronoid_tip_right", "sigmoid_notch_left", "sigmoid_notch_right"};
    static const std::vector<std::string> max_names = {"ANS", "PNS", "A_point", "A", "prosthion", "orbitale_left", "orbitale_right", "nasion", "zygion_left", "zygion_right", "zygomatic_buttress_left", "zygomatic_buttress_right", "infraorbital_foramen_left", "infraorbital_foramen_right"};
    for (std::size_t l = 0; l < o.landmarks->names.size(); ++l) {
      const std::string& name = o.landmarks->names[l];
      const bool mand = std::find(mand_names.begin(), mand_names.end(), name) != mand_names.end();
      const bool maxi = std::find(max_names.begin(), max_names.end(), name) != max_names.end();
      if (!mand && !maxi) continue;
      const Eigen::Vector3d x = o.landmarks->points.row(static_cast<Eigen::Index>(l)).transpose();
      const Eigen::Vector3d c = sub.voxel_coords(x);
      // Core voxels within 3 mm of the landmark.
      const Eigen::Vector3i r = (Eigen::Vector3d::Constant(3.0).cwiseQuotient(ct.spacing_mm)).array().ceil().cast<int>();
      for (int k = std::max(0, int(c.z()) - r.z()); k <= std::min(g.dims.z() - 1, int(c.z()) + r.z()); ++k)
        for (int j = std::max(0, int(c.y()) - r.y()); j <= std::min(g.dims.y() - 1, int(c.y()) + r.y()); ++j)
          for (int i = std::max(0, int(c.x()) - r.x()); i <= std::min(g.dims.x() - 1, int(c.x()) + r.x()); ++i) {
            const std::size_t p = g.idx(i, j, k);
            if (core[p] && (world(p) - x).norm() <= 3.0) (mand ? seeds_mand : seeds_max).push_back(p);
          }
    }
    from_landmarks = !seeds_mand.empty() && !seeds_max.empty();
    if (from_landmarks) rep.seeds = fmt::format("landmarks: {} mandible and {} maxilla seed voxels", seeds_mand.size(), seeds_max.size());
    else rep.warnings.push_back("landmarks given but none lies within 3 mm of bone for both jaws");
  }
  // The occlusal plane (when found): loose pieces (crowns without a bony connection) join the jaw
  // on their side of it.
  bool occlusal = false, chin_in_view = true;
  Eigen::Vector3d plane(0, 0, 0), plane_mid(0, 0, 0);
  auto occl_y = [&](const Eigen::Vector3d& x) { return plane(0) + plane(1) * x.z() + plane(2) * (x.x() - plane_mid.x()); };
  if (o.separate_jaws) {
    // Automatic markers (also added to landmark seeds). The chin is the lowest anterior bone and
    // the top of the bone is maxilla (or cranium). The occlusal plane y = a + b z + c x is fitted to
    // the enamel (the densest tissue, > cortex + 600 HU) in the anterior lower half; bone well
    // below it (4 mm) is mandible and enamel just above it is upper crowns, enamel just below
    // lower crowns, so teeth go to their jaw even where crowns touch; midline bone 15 mm above
    // it is maxilla (palate, nose, cranium). The spine, when present,
    // is the lowest posterior midline bone and reaches the chin's level.
    const Eigen::Vector3d mid = box.center();
    double chin_y = 1e300, top_y = -1e300, spine_y = 1e300, spine_z = 0;
    Eigen::Vector3d chin = Eigen::Vector3d::Zero();
    // The chin: the bone farthest forward and down (1.5 z - y), which is the chin rather than
    // the upper incisors (35 mm higher, a few mm ahead in most bites) or the cervical spine (75 mm
    // behind it, however far down the neck the scan goes within ~100 mm). In a class II bite the
    // incisors can win (LUCY seed 104: 8-15 mm ahead of the chin, 18 mm higher): when that point has
    // enamel within 3 mm (denser than cortex + 600 HU: a tooth, not a chin), the lowest bone within 20 mm
    // behind it (and 15 mm of its x) replaces it if it lies more than 10 mm lower.
    Eigen::Vector3d lowest = Eigen::Vector3d::Constant(1e300);
    for (std::size_t p = 0; p < g.n(); ++p) {
      if (!core[p]) continue;
      const Eigen::Vector3d x = world(p);
      top_y = std::max(top_y, x.y());
      if (1.5 * x.z() - x.y() > 1.5 * chin.z() - chin_y || chin_y > 1e299) chin_y = x.y(), chin = x;
      if (x.z() < mid.z() && std::abs(x.x() - mid.x()) < 15.0 && x.y() < spine_y) spine_y = x.y(), spine_z = x.z();
    }
    bool chin_is_tooth = false;
    for (std::size_t p = 0; p < g.n(); ++p) {
      if (!core[p]) continue;
      const Eigen::Vector3d x = world(p);
      if (x.z() > chin.z() - 20.0 && std::abs(x.x() - chin.x()) < 15.0 && x.y() < lowest.y()) lowest = x;
      chin_is_tooth = chin_is_tooth || (hu[p] >= pk.cortical + 600.0 && (x - chin).squaredNorm() < 9.0);
    }
    if (chin_is_tooth && lowest.y() < chin_y - 10.0) chin_y = lowest.y(), chin = lowest;
    // ... and lies well behind the chin (C1-C3 are 60-80 mm behind it): a jaw's own posterior
    // midline bone within 25 mm of the chin's height was taken for a spine (LUCY seed 104: the
    // spine seed flooded both jaws, 1.0 ml of mandible left).
    const bool spine = spine_y < chin_y + 25.0 && spine_z < chin.z() - 40.0;
    auto in_spine_zone = [&](const Eigen::Vector3d& x) {
      return spine && x.z() < mid.z() && std::abs(x.x() - mid.x()) < 15.0;
    };
    // The chin must be in the field of view: anterior bone running out of the bottom of the grid
    // is a scan that starts above the mandibular body (a cranium-only or skull-base scan); its
    // lowest anterior bone is no chin, and no mandible is made up from it.
    int s_axis = 0;
    for (int a = 1; a < 3; ++a)
      if (std::abs(ct.direction(1, a)) > std::abs(ct.direction(1, s_axis))) s_axis = a;
    const int bottom_index = ct.direction(1, s_axis) > 0 ? 0 : ct.dims(s_axis) - 1;
    auto at_bottom = [&](std::size_t p) { return std::abs(g.ijk(p)(s_axis) + lo(s_axis) - bottom_index) <= 1; };
    double cut_front_mm2 = 0;
    const double slice_mm2 = ct.spacing_mm.prod() / ct.spacing_mm(s_axis);
    for (std::size_t p = 0; p < g.n(); ++p)
      if (core[p] && at_bottom(p) && world(p).z() > chin.z() - 30.0) cut_front_mm2 += slice_mm2;
    chin_in_view = cut_front_mm2 < 20.0;
    if (!chin_in_view)
      rep.warnings.push_back(fmt::format(
          "no mandible in the field of view: {:.0f} mm^2 of anterior bone run out of the bottom of the grid, so the "
          "chin is not in view (at most parts of the rami); all bone labelled maxilla / cranium", cut_front_mm2));
    // Adult bounds of the mandible from its chin (menton): condylion at most ~95 mm above it and
    // ~110 mm behind it (Co-Gn 120-130 mm in adult men); bone beyond these with a 20 mm margin
    // is cranium, and bone below the chin well behind it is the cervical spine or the hyoid.
    // Seeding them whole keeps the jaw's flood out of the skull base and the spine where the
    // joints are fused at thick slices (CThead: 2 mm slices).
    auto beyond_mandible = [&](const Eigen::Vector3d& x) { return x.y() > chin_y + 110.0 || x.z() < chin.z() - 112.0; };
    auto below_and_behind = [&](const Eigen::Vector3d& x) { return x.y() < chin_y - 3.0 && x.z() < chin.z() - 35.0; };
    const double enamel = pk.cortical + 600.0;
    // y = a + b z + c x: the plane may roll (an asymmetric mandible cants it); a plane without
    // the x term sat 1-2 mm off the crowns of one side and left them unseeded (seed 102: three
    // upper crowns flooded from the mandible).
    Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
    Eigen::Vector3d atb = Eigen::Vector3d::Zero();
    std::size_t n_enamel = 0;
    double enamel_front_z = -1e300;
    const double half_y = chin_y + 0.5 * (top_y - chin_y);
    for (std::size_t p = 0; p < g.n(); ++p) {
      if (!core[p] || hu[p] < enamel) continue;
      const Eigen::Vector3d x = world(p);
      if (x.y() > half_y || x.z() < mid.z() - 10.0 || in_spine_zone(x) || hu[p] >= 3000) continue;
      enamel_front_z = std::max(enamel_front_z, x.z());
      const Eigen::Vector3d r(1.0, x.z(), x.x() - mid.x());
      ata += r * r.transpose();
      atb += r * x.y();
      ++n_enamel;
    }
    occlusal = n_enamel >= 200 && std::abs(ata.determinant()) > 1e-9;
    plane_mid = mid;
    if (occlusal) {
      plane = ata.ldlt().solve(atb);
      occlusal = plane.allFinite() && std::abs(plane(1)) < 1.0 && std::abs(plane(2)) < 0.5 &&
                 plane(0) + plane(1) * chin.z() + plane(2) * (chin.x() - mid.x()) > chin_y + 5.0;
    }
    std::size_t before_mand = seeds_mand.size(), before_max = seeds_max.size();
    std::vector<std::size_t> crown_mand, crown_max;
    for (std::size_t p = 0; p < g.n(); ++p) {
      if (!core[p]) continue;
      const Eigen::Vector3d x = world(p);
      if (x.y() > top_y - 3.0 || beyond_mandible(x)) seeds_max.push_back(p);
      if (below_and_behind(x) || (at_bottom(p) && x.z() < chin.z() - 35.0)) seeds_spine.push_back(p);
      // Midline bone well behind the chin is no mandible (a U whose symphysis is ~15 mm deep and
      // whose arms are > 20 mm off the midline from the molars back): below the bite it is the
      // spine or the hyoid, above it the palate and the skull base.
      if (std::abs(x.x() - mid.x()) < 20.0 && x.z() < chin.z() - 50.0)
        (x.y() < (occlusal ? occl_y(x) : chin_y + 35.0) ? seeds_spine : seeds_max).push_back(p);
      if ((x - chin).norm() < 8.0) seeds_mand.push_back(p);
      if (in_spine_zone(x) && x.y() < spine_y + 3.0) seeds_spine.push_back(p);
      // The occlusal plane's seeds hold in the dental region only (the arch reaches ~50 mm behind
      // the chin; a tilted plane extended to the back of the head put the occiput "below the
      // bite": CThead's occipital bone went to the mandible).
      const bool dental = x.z() > chin.z() - 70.0 && !beyond_mandible(x) &&
                          !(std::abs(x.x() - mid.x()) < 20.0 && x.z() < chin.z() - 50.0);
      if (occlusal && dental && !in_spine_zone(x)) {
        const double dy = x.y() - occl_y(x);
        if (dy < -4.0 && x.y() > chin_y - 1.0) seeds_mand.push_back(p);
        // Incisors and canines (the front 14 mm of the arch) only from 4 mm off the plane: with
        // an overbite the upper incisal edges lie below the plane and the lower ones above it
        // (seeding them from 1 mm gave upper incisor tips to the mandible); the watershed
        // splits the edges at the overjet.
        const bool front_teeth = x.z() > enamel_front_z - 14.0;
        const double near_mm = front_teeth ? 4.0 : 1.0, far_mm = front_teeth ? 12.0 : 9.0;
        if (hu[p] >= enamel && dy < -near_mm && dy > -far_mm) crown_mand.push_back(p);
        if (hu[p] >= enamel && dy > near_mm && dy < far_mm) crown_max.push_back(p);
        // Midline bone well above the teeth: palate, nasal skeleton, cranium (the rami are lateral).
        if (dy > 15.0 && std::abs(x.x() - chin.x()) < 25.0) seeds_max.push_back(p);
      }
    }
    // Enamel seeds lie on the crowns' thin shell, so in the depth watershed they flood late, and
    // where two crowns meet in a broad contact the other jaw's front entered the crown's deep
    // dentine first (seed 102: 1.1 ml of upper crowns to the mandible). Each crown seed grows
    // through its crown (bone on the same side of the plane and as far off it as the seeds, for
    // 4 mm of in-plane voxel steps) so that the marker sits in the crown's basin.
    if (occlusal) {
      const double front_z = enamel_front_z - 14.0;
      auto grow = [&](const std::vector<std::size_t>& crown, double sign, std::vector<std::size_t>& out) {
        std::vector<std::uint8_t> seen(g.n(), 0);
        for (std::size_t p : crown) seen[p] = 1;
        out.insert(out.end(), crown.begin(), crown.end());
        const int hops = static_cast<int>(std::ceil(4.0 / min_spacing));
        const std::vector<std::size_t> grown = grow_by_steps(g, crown, hops, [&](std::size_t, std::size_t q) {
          if (seen[q] || !core[q]) return false;
          seen[q] = 1;
          const Eigen::Vector3d x = world(q);
          return sign * (x.y() - occl_y(x)) >= (x.z() > front_z ? 4.0 : 1.0);
        });
        out.insert(out.end(), grown.begin(), grown.end());
      };
      grow(crown_mand, -1.0, seeds_mand);
      grow(crown_max, 1.0, seeds_max);
    }
    if (!occlusal) rep.warnings.push_back(fmt::format("no occlusal plane found ({} enamel voxels above {:.0f} HU, plane {:.1f} {:.3f}): jaws separated from the chin and top seeds only", n_enamel, enamel, plane(0), plane(1)));
    rep.seeds += fmt::format("{}automatic: chin (lowest anterior bone) at ({:.1f}, {:.1f}, {:.1f}) mm, top of bone at y {:.1f} mm{}{}; {} mandible and {} maxilla marker voxels",
                             rep.seeds.empty() ? "" : "; ", chin.x(), chin_y, chin.z(), top_y,
                             occlusal ? fmt::format(", occlusal plane y = {:.1f} + {:.3f} z + {:.3f} x mm from {} enamel voxels", plane(0), plane(1), plane(2), n_enamel) : "",
                             spine ? fmt::format(", spine (lowest posterior midline bone) at y {:.1f}, z {:.1f} mm", spine_y, spine_z) : "",
                             seeds_mand.size() - before_mand, seeds_max.size() - before_max);
  } else {
    rep.seeds = "jaws not separated (all bone labelled maxilla)";
  }
  // Seeded watershed on the inside depth: flood from the deepest frontier voxel first.
  {
    constexpr double kBin = 0.05;  // mm per bucket
    float dmax = 0;
    for (std::size_t p = 0; p < g.n(); ++p)
      if (core[p]) dmax = std::max(dmax, depth.voxels[p]);
    const int nbins = static_cast<int>(dmax / kBin) + 2;
    std::vector<std::deque<std::uint32_t>> bucket(static_cast<std::size_t>(nbins));  // FIFO: fronts at one level advance together
    auto bin_of = [&](std::size_t p) { return std::clamp(static_cast<int>(depth.voxels[p] / kBin), 0, nbins - 1); };
    auto seed = [&](const std::vector<std::size_t>& s, std::uint8_t l) {
      for (std::size_t p : s)
        if (!lab[p]) {
          lab[p] = l;
          bucket[bin_of(p)].push_back(static_cast<std::uint32_t>(p));
        }
    };
    if (o.separate_jaws) {
      seed(seeds_spine, kSpine);
      if (chin_in_view || from_landmarks) seed(seeds_mand, kMand);
    }
    seed(seeds_max, kMax);
    if (!o.separate_jaws) {
      for (std::size_t p = 0; p < g.n(); ++p)
        if (core[p]) lab[p] = kMax;
    } else {
      const std::ptrdiff_t sx = 1, sy = g.dims.x(), sz = static_cast<std::ptrdiff_t>(g.dims.x()) * g.dims.y();
      int top = nbins - 1;
      while (top >= 0) {
        if (bucket[top].empty()) {
          --top;
          continue;
        }
        const std::size_t p = bucket[top].front();
        bucket[top].pop_front();
        const Eigen::Vector3i c = g.ijk(p);
        const std::array<std::pair<bool, std::ptrdiff_t>, 6> nb{{{c.x() > 0, -sx}, {c.x() + 1 < g.dims.x(), sx},
                                                                 {c.y() > 0, -sy}, {c.y() + 1 < g.dims.y(), sy},
                                                                 {c.z() > 0, -sz}, {c.z() + 1 < g.dims.z(), sz}}};
        for (const auto& [ok, d] : nb) {
          if (!ok) continue;
          const std::size_t q = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(p) + d);
          if (!core[q] || lab[q]) continue;
          lab[q] = lab[p];
          const int b = std::min(bin_of(q), top);  // never above the current level
          bucket[b].push_back(static_cast<std::uint32_t>(q));
        }
      }
    }
  }
  // Pieces without a label (small or seedless): join the jaw within attach_mm, else removed.
  {
    const int steps = static_cast<int>(std::ceil(o.attach_mm / min_spacing));
    std::vector<std::uint8_t> reach = lab;
    for (std::uint8_t& r : reach)
      if (r == kSpine) r = 0;
    std::vector<std::size_t> front;
    for (std::size_t p = 0; p < g.n(); ++p)
      if (reach[p]) front.push_back(p);
    grow_by_steps(g, std::move(front), steps, [&](std::size_t p, std::size_t q) {
      if (reach[q] || (core[q] && lab[q])) return false;
      reach[q] = reach[p];
      return true;
    });
    std::vector<std::array<std::size_t, 8>> votes(static_cast<std::size_t>(ncomp) + 1);
    for (auto& v : votes) v.fill(0);
    std::vector<double> side(static_cast<std::size_t>(ncomp) + 1, 0.0);  // summed height over the plane
    for (std::size_t p = 0; p < g.n(); ++p) {
      if (!comp[p] || lab[p]) continue;
      if (reach[p]) ++votes[comp[p]][reach[p]];
      if (occlusal) {
        const Eigen::Vector3d x = world(p);
        side[comp[p]] += x.y() - occl_y(x);
      }
    }
    // A loose crown touching the other jaw's crowns in occlusion is reached by that jaw first
    // (seed 102: three upper crowns, 1.1 ml, went to the mandible; our crowns have no roots, so
    // a crown is loose when its crest gap exceeds a voxel): a piece within reach of a jaw goes to
    // the jaw on its side of the occlusal plane.
    if (occlusal && o.separate_jaws)
      for (int c = 1; c <= ncomp; ++c) {
        auto& v = votes[static_cast<std::size_t>(c)];
        if (v[kMand] + v[kMax] == 0) continue;
        const bool above = side[static_cast<std::size_t>(c)] > 0;
        v[above ? kMax : kMand] += v[kMand] + v[kMax] + 1;
      }
    std::size_t removed = 0;
    for (std::size_t p = 0; p < g.n(); ++p) {
      if (!comp[p]) continue;
      if (lab[p] == kSpine) {
        lab[p] = kRemoved;
        ++removed;
        continue;
      }
      if (lab[p]) continue;
      const auto& v = votes[comp[p]];
      lab[p] = v[kMand] > v[kMax] ? kMand : v[kMax] > 0 ? kMax : kRemoved;
      removed += lab[p] == kRemoved;
    }
    rep.removed_ml = static_cast<double>(removed) * voxel_ml;
  }
  std::size_t n_mand = 0, n_max = 0;
  for (std::uint8_t l : lab) n_mand += l == kMand, n_max += l == kMax;
  rep.mandible_ml = static_cast<double>(n_mand) * voxel_ml;
  rep.maxilla_ml = static_cast<double>(n_max) * voxel_ml;
  if (o.separate_jaws && chin_in_view && rep.mandible_ml < 15.0)
    rep.warnings.push_back(fmt::format("mandible only {:.1f} ml (an adult mandible is 40-80 ml): cropped volume, edentulous or not in the field of view?", rep.mandible_ml));

  // --- 4. surfaces of the jaws -------------------------------------------------------------
  auto bone_surface = [&](std::uint8_t which, int target) -> TriMesh {
    Eigen::Vector3i a = g.dims, b = Eigen::Vector3i::Constant(-1);
    for (std::size_t p = 0; p < g.n(); ++p)
      if (lab[p] == which) {
        const Eigen::Vector3i c = g.ijk(p);
        a = a.cwiseMin(c);
        b = b.cwiseMax(c);
      }
    if (b.x() < 0) return {};
    a -= Eigen::Vector3i::Constant(3);
    b += Eigen::Vector3i::Constant(3);
    VolumeF f;
    f.dims = b - a + Eigen::Vector3i::Ones();
    f.spacing_mm = ct.spacing_mm;
    f.direction = ct.direction;
    f.origin_mm = sub.world(a.x(), a.y(), a.z());
    const float low = static_cast<float>(pk.soft), high = static_cast<float>(pk.cortical);
    f.voxels.assign(f.num_voxels(), low);
    // near: within 2 voxels of the label
    std::vector<std::uint8_t> near(g.n(), 0);
    for (std::size_t p = 0; p < g.n(); ++p) near[p] = lab[p] == which;
    morph(g, near, 2, true);
    for (int k = 0; k < f.dims.z(); ++k)
      for (int j = 0; j < f.dims.y(); ++j)
        for (int i = 0; i < f.dims.x(); ++i) {
          const Eigen::Vector3i c(a.x() + i, a.y() + j, a.z() + k);
          if ((c.array() < 0).any() || (c.array() >= g.dims.array()).any()) continue;
          if (i == 0 || j == 0 || k == 0 || i + 1 == f.dims.x() || j + 1 == f.dims.y() || k + 1 == f.dims.z()) continue;
          const std::size_t p = g.idx(c.x(), c.y(), c.z());
          float v = low;
          if (lab[p] == which) v = hu[p] >= rep.bone_iso_hu ? hu[p] : high;
          else if (near[p] && !mask[p]) v = std::min<float>(hu[p], static_cast<float>(rep.bone_iso_hu) - 1.0f);
          f.voxels[f.index(i, j, k)] = v;
        }
    SurfaceOptions so;
    so.iso = rep.bone_iso_hu;
    so.smoothing_iterations = o.smoothing_iterations;
    so.smoothing_passband = o.smoothing_passband;
    so.target_vertices = target;
    so.min_component_area_mm2 = 10.0;
    return extract_surface(f, so);
  };
  begin("mandible surface");
  if (o.separate_jaws) out.mandible = bone_surface(kMand, o.bone_target_vertices);
  begin("maxilla surface");
  out.maxilla = bone_surface(kMax, o.bone_target_vertices);
  // --- 6. the model's skull: maxilla / cranium cut, landmarks ------------------------------
  if (o.model != nullptr && o.separate_jaws) {
    begin("model fit");
    out.skull = fit_skull(*o.model, out.mandible, out.maxilla, o.guide);
    rep.model_fit = out.skull.to_json();
  }
  if (out.skull.fitted) {
    bool mandible_changed = false;  // re-contoured once, after the re-split and the other-bone cut
    if (o.guide.resplit) {
      // The fitted jaws as the prior of the split: a voxel near the other fitted jaw and closer to
      // it than to its own goes to the other.
      begin("jaw split by the model");
      const double cap = o.guide.resplit_within_mm + o.guide.resplit_closer_mm + 2.0;
      // A move needs the other jaw within reach, so both grids are needed only in the fitted
      // mandible's box (+ the cap): beyond it no voxel is near the mandible, and a mandible voxel
      // there is other bone (the cut below). Outside a grid the distance reads +cap, a true lower
      // bound. (Clipping the mandible's grid to the box both jaws share, as before, left the
      // rami behind the maxilla unsplit: 2.0 ml in a jaws-only view.)
      const ModelPart& mp = o.model->parts[static_cast<std::size_t>(o.model->find_part("mandible"))];
      const Eigen::MatrixX3d mv = out.skull.head.middleRows(mp.first_vertex, mp.num_vertices);
      const Eigen::AlignedBox3d mandible_box(Eigen::Vector3d(mv.colwise().minCoeff().transpose().array() - cap),
                                             Eigen::Vector3d(mv.colwise().maxCoeff().transpose().array() + cap));
      const PartDistance d_mand(*o.model, out.skull, "mandible", cap, 1.5, false);
      const PartDistance d_max(*o.model, out.skull, "maxilla", cap, 1.5, false, mandible_box);
      std::size_t to_max = 0, to_mand = 0;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 4096) reduction(+ : to_max, to_mand)
      for (std::size_t p = 0; p < g.n(); ++p) {
        if (lab[p] != kMand && lab[p] != kMax) continue;
        const Eigen::Vector3d x = world(p);
        const double own = lab[p] == kMand ? d_mand(x) : d_max(x), other = lab[p] == kMand ? d_max(x) : d_mand(x);
        if (other <= o.guide.resplit_within_mm && own - other >= o.guide.resplit_closer_mm) {
          (lab[p] == kMand ? to_max : to_mand) += 1;
          lab[p] = lab[p] == kMand ? kMax : kMand;
        }
      }
      rep.model_fit["resplit_ml"] = {{"mandible_to_maxilla", static_cast<double>(to_max) * voxel_ml},
                                     {"maxilla_to_mandible", static_cast<double>(to_mand) * voxel_ml}};
      rep.mandible_ml += static_cast<double>(to_mand) * voxel_ml - static_cast<double>(to_max) * voxel_ml;
      rep.maxilla_ml += static_cast<double>(to_max) * voxel_ml - static_cast<double>(to_mand) * voxel_ml;
      mandible_changed = to_max + to_mand > 0;
    }
    begin("cranium cut");
    const double margin = o.guide.maxilla_margin_mm;
    const PartDistance region(*o.model, out.skull, "maxilla", margin + 2.0, 2.0);
    std::size_t n_cran = 0;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 4096) reduction(+ : n_cran)
    for (std::size_t p = 0; p < g.n(); ++p)
      if (lab[p] == kMax && region(world(p)) > margin) {
        lab[p] = kCranium;
        ++n_cran;
      }
    rep.cranium_ml = static_cast<double>(n_cran) * voxel_ml;
    rep.maxilla_ml -= rep.cranium_ml;
    {
      // Not skull: mandible pieces wholly farther than the margin from the fitted mandible (the
      // hyoid, a vertebra seeded from the chin), and cranium pieces that lie wholly below the top
      // of the fitted mandible (the atlas, the axis: the cervical spine below the skull base; a
      // cranium reaches far above it) are other bone.
      const ModelPart& mp = o.model->parts[static_cast<std::size_t>(o.model->find_part("mandible"))];
      const double top = out.skull.head.middleRows(mp.first_vertex, mp.num_vertices).col(1).maxCoeff();
      const PartDistance d_mand(*o.model, out.skull, "mandible", margin + 2.0, 2.0);
      std::vector<int> pieces;
      std::vector<std::size_t> piece_sizes;
      // Mandible pieces: the nearest voxel of each to the fitted mandible.
      const int nm = label_components(g, lab, kMand, pieces, piece_sizes);
      std::vector<double> piece_near(static_cast<std::size_t>(nm) + 1, 1e300);
      for (std::size_t p = 0; p < g.n(); ++p)
        if (pieces[p] > 0) {
          double& near = piece_near[static_cast<std::size_t>(pieces[p])];
          if (near > margin) near = std::min(near, d_mand(world(p)));
        }
      std::size_t n_other = 0;
      for (std::size_t p = 0; p < g.n(); ++p)
        if (pieces[p] > 0 && piece_near[static_cast<std::size_t>(pieces[p])] > margin) {
          lab[p] = kRemoved;
          ++n_other;
        }
      const int np = label_components(g, lab, kCranium, pieces, piece_sizes);
      std::vector<double> piece_top(static_cast<std::size_t>(np) + 1, -1e300);
      for (std::size_t p = 0; p < g.n(); ++p)
        if (pieces[p] > 0) piece_top[static_cast<std::size_t>(pieces[p])] = std::max(piece_top[static_cast<std::size_t>(pieces[p])], world(p).y());
      std::size_t n_spine = 0;
      for (std::size_t p = 0; p < g.n(); ++p)
        if (pieces[p] > 0 && piece_top[static_cast<std::size_t>(pieces[p])] < top - 5.0) {
          lab[p] = kRemoved;
          ++n_spine;
        }
      rep.mandible_ml -= static_cast<double>(n_other) * voxel_ml;
      rep.cranium_ml -= static_cast<double>(n_spine) * voxel_ml;
      rep.removed_ml += static_cast<double>(n_other + n_spine) * voxel_ml;
      rep.model_fit["other_bone_ml"] = {{"from_mandible", static_cast<double>(n_other) * voxel_ml},
                                        {"from_cranium", static_cast<double>(n_spine) * voxel_ml}};
      mandible_changed = mandible_changed || n_other > 0;
    }
    begin("mandible surface");
    if (mandible_changed) out.mandible = bone_surface(kMand, o.bone_target_vertices);
    begin("maxilla surface");
    out.maxilla = bone_surface(kMax, o.bone_target_vertices);
    begin("cranium surface");
    out.cranium = bone_surface(kCranium, o.bone_target_vertices);
    begin("landmarks");
    out.landmarks = place_landmarks(*o.model, out.skull, {{"mandible", &out.mandible}, {"maxilla", &out.maxilla}});
  } else if (o.model != nullptr && o.separate_jaws) {
    rep.warnings.push_back(fmt::format("model guide: {}; no cranium label, no landmarks", out.skull.reason));
  }
  rep.mandible_vertices = out.mandible.num_vertices();
  rep.maxilla_vertices = out.maxilla.num_vertices();
  rep.cranium_vertices = out.cranium.num_vertices();

  // --- 5. skin ----------------------------------------------------------------------------
  begin("skin mask");
  std::vector<std::uint8_t> skin(full.n());
  for (std::size_t p = 0; p < full.n(); ++p) skin[p] = ct.voxels[p] >= rep.skin_iso_hu && head[p];
  detail::keep_largest_component(full, skin);
  std::vector<std::uint8_t> skin_solid = skin;
  fill_holes(full, skin_solid, [](int, const std::vector<int>&) { return true; });
  int axial = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(ct.direction(1, a)) > std::abs(ct.direction(1, axial))) axial = a;
  fill_holes_2d(full, skin_solid, axial, threads);
  std::size_t head_voxels = 0;
  for (std::uint8_t s : skin_solid) head_voxels += s;
  rep.head_ml = static_cast<double>(head_voxels) * voxel_ml;
  begin("skin surface");
  {
    // The skin is contoured on blocks of about face_resolution_mm (block means of the field below):
    // a 0.48 mm grid gives millions of vertices for detail the skin does not have.
    Eigen::Vector3i b = Eigen::Vector3i::Ones();
    if (o.face_resolution_mm > 0)
      for (int a = 0; a < 3; ++a) b(a) = std::max(1, static_cast<int>(std::floor(o.face_resolution_mm / ct.spacing_mm(a) + 1e-9)));
    const Eigen::Vector3i nb = (ct.dims + b - Eigen::Vector3i::Ones()).cwiseQuotient(b);
    VolumeF f;
    f.dims = nb + Eigen::Vector3i::Constant(2);  // one block of air all round: closed
    f.spacing_mm = ct.spacing_mm.cwiseProduct(b.cast<double>());
    f.direction = ct.direction;
    f.origin_mm = ct.world(0.5 * (b.x() - 1) - b.x(), 0.5 * (b.y() - 1) - b.y(), 0.5 * (b.z() - 1) - b.z());
    f.voxels.assign(f.num_voxels(), 0.0f);
    std::vector<float> count(f.num_voxels(), 0.0f);
    const float iso = static_cast<float>(rep.skin_iso_hu);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int kb = 0; kb < nb.z(); ++kb)
      for (int k = kb * b.z(); k < std::min(ct.dims.z(), (kb + 1) * b.z()); ++k)
        for (int j = 0; j < ct.dims.y(); ++j)
          for (int i = 0; i < ct.dims.x(); ++i) {
            const std::size_t p = full.idx(i, j, k);
            const float v = ct.voxels[p];
            float x;
            if (skin_solid[p]) x = v >= iso ? v : static_cast<float>(pk.soft);
            else x = v < iso ? v : static_cast<float>(pk.air);
            const std::size_t q = f.index(i / b.x() + 1, j / b.y() + 1, kb + 1);
            f.voxels[q] += x;
            count[q] += 1.0f;
          }
    for (std::size_t q = 0; q < f.voxels.size(); ++q)
      f.voxels[q] = count[q] > 0 ? f.voxels[q] / count[q] : static_cast<float>(pk.air);
    SurfaceOptions so;
    so.iso = rep.skin_iso_hu;
    so.smoothing_iterations = o.smoothing_iterations;
    so.smoothing_passband = o.smoothing_passband;
    so.largest_component_only = true;
    so.target_vertices = o.face_target_vertices;
    TriMesh skin_mesh = extract_surface(f, so);
    bool cut_by_model = false;
    if (o.crop_face && skin_mesh.num_faces() > 0 && out.skull.fitted && o.guide.cut_face) {
      // Where the fitted model's face ends.
      try {
        skin_mesh = crop_to_model_face(skin_mesh, *o.model, out.skull);
        cut_by_model = true;
      } catch (const NumericalError& e) {
        rep.warnings.push_back(fmt::format("model guide: the model's face could not be fitted to the skin ({}); "
                                           "the face is cut in front of the condyles instead", e.what()));
      }
    }
    if (o.crop_face && skin_mesh.num_faces() > 0 && !cut_by_model) {
      // In front of the condyles: the mandible's most posterior point (else the head's centre).
      double zc = 0;
      if (out.mandible.num_vertices() > 0) zc = out.mandible.V.col(2).minCoeff();
      else zc = 0.5 * (skin_mesh.V.col(2).minCoeff() + skin_mesh.V.col(2).maxCoeff());
      std::vector<int> keep;
      for (int t = 0; t < skin_mesh.num_faces(); ++t) {
        bool in = true;
        for (int c = 0; c < 3; ++c) in = in && skin_mesh.V(skin_mesh.F(t, c), 2) >= zc;
        if (in) keep.push_back(t);
      }
      skin_mesh = submesh(skin_mesh, keep);
    }
    out.face = std::move(skin_mesh);
  }
  rep.face_vertices = out.face.num_vertices();

  // --- 6. label volume --------------------------------------------------------------------
  begin("labels");
  out.labels.dims = ct.dims;
  out.labels.spacing_mm = ct.spacing_mm;
  out.labels.origin_mm = ct.origin_mm;
  out.labels.direction = ct.direction;
  out.labels.voxels.assign(full.n(), 0);
  for (std::size_t p = 0; p < full.n(); ++p) out.labels.voxels[p] = skin_solid[p] ? 1 : 0;
  for (std::size_t p = 0; p < g.n(); ++p)
    if (lab[p]) out.labels.voxels[to_full(p)] = lab[p];
  begin("");
  return out;
}

}  // namespace sculptor::volume
