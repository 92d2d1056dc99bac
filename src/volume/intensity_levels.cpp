// Step 1 of the CT segmentation: calibration, histogram levels, orientation (intensity_levels.hpp).
#include "sculptor/volume/intensity_levels.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "sculptor/core/error.hpp"
#include "sculptor/volume/orient.hpp"

namespace sculptor::volume {

HistogramPeaks histogram_peaks(const std::vector<std::int16_t>& v) {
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
  HistogramPeaks p;
  const auto [air, air_count] = mode(-1024, -600);
  p.air_hu = air_count > 0 ? air : -1000.0;
  if (air_count <= 0) p.warnings.push_back("no air in the volume (cropped inside the head?); air taken as -1000 HU");
  p.soft_tissue_hu = mode(-250, 250).first;
  const int o0 = static_cast<int>(p.soft_tissue_hu) + 150 - lo;
  double total = 0, sum = 0;
  for (int b = o0; b < nb; ++b) total += h[b], sum += h[b] * b;
  if (total < 1) {
    p.otsu_hu = p.cortical_hu = NAN;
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
  p.otsu_hu = tb + lo + 0.5;
  p.cortical_hu = mode(p.otsu_hu, std::min(2400.0, p.soft_tissue_hu + 2200)).first;
  return p;
}

IntensityLevels intensity_levels(const HistogramPeaks& peaks, const IntensityCalibration* cal,
                                 const SegmentOptions& o) {
  double air = peaks.air_hu, soft = peaks.soft_tissue_hu, cortical = peaks.cortical_hu, otsu = peaks.otsu_hu;
  const bool saturated = cal != nullptr && cal->bone_saturated;
  if (cal != nullptr) {
    // All bone at one saturated value leaves no cortical mode or Otsu class.
    air = cal->to_hu(cal->air_stored);
    soft = cal->to_hu(cal->soft_stored);
    if (saturated) {
      const double step = cal->slope * (cal->max_stored - cal->min_stored) / std::max(1, cal->distinct_values - 1);
      cortical = cal->to_hu(cal->max_stored);
      otsu = cortical - 0.75 * step;
    }
  }
  IntensityLevels l;
  l.air_peak_hu = air;
  l.soft_peak_hu = soft;
  l.cortical_peak_hu = cortical;
  l.skin_iso_hu = o.skin_iso_hu != 0 ? o.skin_iso_hu : 0.5 * (air + soft);
  l.bone_iso_hu = o.bone_iso_hu != 0 ? o.bone_iso_hu
                  : saturated ? otsu  // the edge is above the window: the last level below saturation
                              : 0.5 * (soft + cortical);
  l.bone_threshold_hu = o.bone_threshold_hu != 0 ? o.bone_threshold_hu : std::max(otsu, l.bone_iso_hu);
  return l;
}

namespace {

nlohmann::json calibration_json(const IntensityCalibration& cal) {
  return {{"encoding", to_string(cal.encoding)}, {"slope", cal.slope}, {"intercept", cal.intercept},
          {"stored_range", {cal.min_stored, cal.max_stored}}, {"distinct_values", cal.distinct_values},
          {"air_stored", cal.air_stored}, {"soft_tissue_stored", cal.soft_stored},
          {"bone_stored", cal.bone_stored}, {"air_clipped", cal.air_clipped},
          {"bone_saturated", cal.bone_saturated}, {"padding", cal.has_padding}, {"reasons", cal.reasons}};
}

nlohmann::json orientation_json(const OrientationReport& orient) {
  return {{"header", orient.axes_string(false)}, {"anatomy", orient.axes_string(true)},
          {"header_agrees", orient.header_agrees}, {"left_right_decided", orient.left_right_decided},
          {"anterior_decided", orient.anterior_decided}, {"superior_decided", orient.superior_decided},
          {"symmetry_lr", orient.symmetry_dice_lr}, {"symmetry_ap", orient.symmetry_dice_ap},
          {"protrusion_front_mm", orient.protrusion_front_mm}, {"protrusion_back_mm", orient.protrusion_back_mm},
          {"nose_down_mm", orient.nose_down_mm}, {"cranium_cue", orient.cranium_cue},
          {"neck_cue", orient.neck_cue}, {"superior_score", orient.superior_score},
          {"evidence", orient.evidence}};
}

}  // namespace

PreparedCt prepare_ct(const VolumeI16& ct, const SegmentOptions& o) {
  PreparedCt out;
  const IntensityCalibration& cal = out.calibration;
  if (o.calibrate) {
    out.calibration = calibrate_intensity(ct, o.calibration);
    out.hu = apply_calibration(ct, cal);
    out.intensity = calibration_json(cal);
    if (cal.encoding != IntensityEncoding::Hounsfield || cal.bone_saturated)
      out.warnings.push_back(fmt::format("intensities: {}{} (HU = {:.4g} * stored {:+.1f}); report.json 'intensity' says why",
                                         to_string(cal.encoding), cal.bone_saturated ? ", bone saturated" : "", cal.slope,
                                         cal.intercept));
  } else {
    const auto [mn, mx] = std::minmax_element(ct.voxels.begin(), ct.voxels.end());
    SCULPTOR_CHECK(*mn != *mx, NumericalError, "segment_ct: the volume is constant ({} HU): nothing to segment", *mn);
    out.hu = ct;
  }
  HistogramPeaks peaks = histogram_peaks(out.hu.voxels);
  // The histogram's warnings are superseded by the calibration's levels when it ran.
  if (!o.calibrate) out.warnings.insert(out.warnings.end(), peaks.warnings.begin(), peaks.warnings.end());
  const IntensityLevels& l = out.levels = intensity_levels(peaks, o.calibrate ? &cal : nullptr, o);
  {
    std::size_t tissue = 0;
    for (std::int16_t x : out.hu.voxels) tissue += x >= l.skin_iso_hu;
    SCULPTOR_CHECK(tissue > 0, NumericalError, "segment_ct: no tissue above {:.0f} HU (an empty, all-air volume)", l.skin_iso_hu);
  }
  SCULPTOR_CHECK(std::isfinite(l.bone_iso_hu) && std::isfinite(l.bone_threshold_hu), NumericalError,
                 "segment_ct: no voxels above soft tissue ({:.0f} HU): no bone in the volume", l.soft_peak_hu);
  if (o.orient_from_anatomy) {
    const OrientationReport orient = orient_from_anatomy(out.hu, l.skin_iso_hu, l.bone_iso_hu, o.orientation);
    out.orientation = orientation_json(orient);
    if (!orient.header_agrees)
      out.warnings.push_back(fmt::format("orientation: the header says {}, the anatomy {}; the anatomy's is used "
                                         "(report.json 'orientation' lists the cues; --orientation header keeps the header's)",
                                         orient.axes_string(false), orient.axes_string(true)));
  }
  return out;
}

}  // namespace sculptor::volume
