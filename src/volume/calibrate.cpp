// Intensity calibration from the histogram (calibrate.hpp).
#include "sculptor/volume/calibrate.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "sculptor/core/error.hpp"

namespace sculptor::volume {
namespace {

// Occupied stored values and their counts, ascending.
struct Histogram {
  std::vector<int> value;
  std::vector<double> count;
  double total = 0;
  int size() const { return static_cast<int>(value.size()); }
};

Histogram stored_histogram(const std::vector<std::int16_t>& v) {
  std::vector<double> h(65536, 0.0);
  for (std::int16_t x : v) h[static_cast<std::size_t>(x + 32768)] += 1;
  Histogram out;
  for (int b = 0; b < 65536; ++b)
    if (h[b] > 0) {
      out.value.push_back(b - 32768);
      out.count.push_back(h[b]);
      out.total += h[b];
    }
  return out;
}

// Gaussian-smoothed density at each occupied value (sigma in stored units), so that modes are
// found on a curve, not on single noisy bins.
std::vector<double> smoothed(const Histogram& h, int first, int last, double sigma) {
  std::vector<double> s(h.value.size(), 0.0);
  // Prefix over values: occupied values can be dense (16-bit) or sparse (8-bit mapped).
  for (int a = first; a <= last; ++a) {
    double acc = 0;
    for (int b = a; b >= first && h.value[a] - h.value[b] <= 3 * sigma; --b)
      acc += h.count[b] * std::exp(-0.5 * std::pow((h.value[a] - h.value[b]) / sigma, 2));
    for (int b = a + 1; b <= last && h.value[b] - h.value[a] <= 3 * sigma; ++b)
      acc += h.count[b] * std::exp(-0.5 * std::pow((h.value[b] - h.value[a]) / sigma, 2));
    s[a] = acc;
  }
  return s;
}

// Index of the largest smoothed value with stored value in [lo, hi] (and index in
// [first, last]); -1 when none.
int mode_in(const Histogram& h, const std::vector<double>& s, int first, int last, double lo, double hi) {
  int best = -1;
  for (int a = first; a <= last; ++a)
    if (h.value[a] >= lo && h.value[a] <= hi && (best < 0 || s[a] > s[best])) best = a;
  return best;
}

}  // namespace

const char* to_string(IntensityEncoding e) {
  switch (e) {
    case IntensityEncoding::Hounsfield: return "hounsfield";
    case IntensityEncoding::HounsfieldPlus1024: return "hounsfield+1024";
    case IntensityEncoding::RawScaled: return "raw-scaled";
    case IntensityEncoding::Window8BitSoftTissue: return "8bit-soft-tissue-window";
    case IntensityEncoding::Window8BitBone: return "8bit-bone-window";
    case IntensityEncoding::Window8BitFull: return "8bit-full-range";
  }
  return "unknown";
}

void CalibrateOptions::validate() const {
  SCULPTOR_CHECK(soft_window_width_hu > 0 && bone_window_width_hu > 0, InvalidArgument,
                 "CalibrateOptions: window widths must be > 0 (got {} and {})", soft_window_width_hu,
                 bone_window_width_hu);
}

IntensityCalibration calibrate_intensity(const VolumeI16& ct, const CalibrateOptions& o) {
  o.validate();
  SCULPTOR_CHECK(!ct.voxels.empty(), InvalidArgument, "calibrate_intensity: empty volume");
  // Anchors of the map (calibrate.hpp): the soft-tissue mode and, where bone is resolved in an
  // 8-bit export whose air is clipped, the cortical mode at the middle of the adult range
  // (1200-1800 HU).
  constexpr double kAirHu = -1000.0, kCorticalHu = 1500.0;
  const Histogram h = stored_histogram(ct.voxels);
  IntensityCalibration c;
  c.distinct_values = h.size();
  c.min_stored = h.value.front();
  c.max_stored = h.value.back();
  SCULPTOR_CHECK(h.size() > 1, NumericalError, "calibrate_intensity: the volume is constant ({}): nothing to segment",
                 h.value.front());
  const int n = h.size();
  // A windowed export uses most of its 256 grey levels; a phantom with a handful of exact values
  // is read as integers.
  const bool eight_bit = n <= 256 && n >= 32;
  // Plateaus: a value at either end holding far more voxels than its neighbour is a clip
  // (window edge, saturation) or the padding outside the scanner's circular field of view.
  int first = 0, last = n - 1;
  const bool bottom_plateau = h.count[0] >= 0.02 * h.total && h.count[0] >= 8 * h.count[1];
  if (bottom_plateau && !eight_bit && h.value[1] - h.value[0] >= 100) {
    c.has_padding = true;
    c.padding_stored = h.value[0];
    first = 1;
    c.reasons.push_back(fmt::format("{:.1f} % of the voxels at the minimum {} with no value within 100 of it: padding outside the "
                                    "field of view (treated as air)", 100.0 * h.count[0] / h.total, h.value[0]));
  }
  const double above_bottom = h.total - (bottom_plateau ? h.count[0] : 0.0);
  const bool top_plateau = h.count[n - 1] >= 0.01 * above_bottom && h.count[n - 1] >= 8 * h.count[n - 2];
  const double range = h.value[last] - h.value[first];
  const double sigma = eight_bit ? std::max(1.0, 1.5 * range / std::max(1, n - 1)) : std::max(2.0, range / 500.0);
  const std::vector<double> s = smoothed(h, first, last, sigma);

  if (eight_bit) {
    // Grey levels of a windowed export (or a stack mapped by a window).
    c.air_clipped = bottom_plateau;
    c.bone_saturated = top_plateau;
    const int interior_first = bottom_plateau ? 1 : 0, interior_last = top_plateau ? n - 2 : n - 1;
    const double lo = h.value[0];
    int air = bottom_plateau ? 0 : mode_in(h, s, interior_first, interior_last, lo, lo + 0.12 * range);
    if (air < 0) air = 0;
    c.air_stored = h.value[air];
    const int soft = mode_in(h, s, interior_first, interior_last, c.air_stored + 0.1 * range, c.air_stored + 0.7 * range);
    SCULPTOR_CHECK(soft >= 0, NumericalError, "calibrate_intensity: {} grey levels but no soft-tissue mode between them", n);
    c.soft_stored = h.value[soft];
    c.reasons.push_back(fmt::format("{} distinct values ({}..{}): an 8-bit export", n, h.value[0], h.value[n - 1]));
    if (c.bone_saturated) {
      c.encoding = IntensityEncoding::Window8BitSoftTissue;
      c.bone_stored = h.value[n - 1];
      c.slope = o.soft_window_width_hu / range;
      c.reasons.push_back(fmt::format(
          "{:.1f} % of the non-background voxels at the maximum {}: bone saturated, a soft-tissue window; its width "
          "taken as W{:.0f} (the common preset)",
          100.0 * h.count[n - 1] / above_bottom, h.value[n - 1], o.soft_window_width_hu));
    } else {
      const int bone = mode_in(h, s, interior_first, interior_last,
                               c.soft_stored + 0.25 * (h.value[interior_last] - c.soft_stored), h.value[interior_last]);
      const bool bone_found = bone >= 0 && h.value[bone] > c.soft_stored;
      c.bone_stored = bone_found ? h.value[bone] : h.value[n - 1];
      if (c.air_clipped && bone_found) {
        c.encoding = IntensityEncoding::Window8BitBone;
        c.slope = (kCorticalHu - o.soft_tissue_hu) / (c.bone_stored - c.soft_stored);
        c.reasons.push_back(fmt::format("air clipped at {} ({:.1f} % of the voxels) and bone resolved: a bone window; soft "
                                        "tissue -> {:.0f} HU and the cortical mode {} -> {:.0f} HU",
                                        h.value[0], 100.0 * h.count[0] / h.total, o.soft_tissue_hu, c.bone_stored, kCorticalHu));
      } else {
        c.encoding = IntensityEncoding::Window8BitFull;
        c.slope = (o.soft_tissue_hu - kAirHu) / (c.soft_stored - c.air_stored);
        c.reasons.push_back(fmt::format("air ({}) and bone ({}) both resolved: a full-range export; air -> -1000 HU, soft "
                                        "tissue -> {:.0f} HU", c.air_stored, c.bone_stored, o.soft_tissue_hu));
      }
    }
    c.intercept = o.soft_tissue_hu - c.slope * c.soft_stored;
  } else {
    // Integer CT values: HU with some offset (and, for CBCT grey values, some scale).
    // Modes of the smoothed histogram: local maxima over +-sigma, at least 1 % of the highest.
    double top_s = 0;
    for (int a = first; a <= last; ++a) top_s = std::max(top_s, s[a]);
    std::vector<int> peaks;
    for (int a = first; a <= last; ++a) {
      if (s[a] < 0.01 * top_s) continue;
      bool is_max = true;
      for (int b = a - 1; b >= first && h.value[a] - h.value[b] <= sigma && is_max; --b) is_max = s[b] <= s[a];
      for (int b = a + 1; b <= last && h.value[b] - h.value[a] <= sigma && is_max; ++b) is_max = s[b] < s[a];
      if (is_max) peaks.push_back(a);
    }
    // Air and soft tissue: the pair of modes whose separation is nearest 1040 HU (as a ratio, so
    // a CBCT scale is allowed) with the most voxels in its weaker mode. Padding outside the
    // field of view (blended into air where a resampler interpolated it) and the cortical mode
    // pair up worse.
    int air = -1, soft = -1;
    double best = 0;
    for (std::size_t i = 0; i < peaks.size(); ++i)
      for (std::size_t j = i + 1; j < peaks.size(); ++j) {
        const double sep = h.value[peaks[j]] - h.value[peaks[i]];
        const double score = std::min(s[peaks[i]], s[peaks[j]]) * std::exp(-3.0 * std::abs(std::log(sep / (o.soft_tissue_hu - kAirHu))));
        if (score > best) best = score, air = peaks[i], soft = peaks[j];
      }
    const bool air_found = air >= 0;
    if (!air_found) soft = peaks.empty() ? last : peaks.back();
    c.air_clipped = false;
    c.bone_saturated = top_plateau;
    c.soft_stored = h.value[soft];
    c.air_stored = air_found ? h.value[air] : c.soft_stored - (o.soft_tissue_hu - kAirHu);
    if (!air_found) c.reasons.push_back("no air mode (cropped inside the head?): air taken 1040 below the soft-tissue mode");
    const int top = top_plateau ? last - 1 : last;
    const int bone = mode_in(h, s, first, top, c.soft_stored + 0.5 * (c.soft_stored - c.air_stored), h.value[top]);
    c.bone_stored = bone >= 0 ? h.value[bone] : h.value[top];
    double slope = (o.soft_tissue_hu - kAirHu) / (c.soft_stored - c.air_stored);
    if (std::abs(slope - 1.0) < 0.1) slope = 1.0;
    // Slope 1: the intercept from both anchors; then snapped to the two common encodings.
    double intercept = slope == 1.0 ? 0.5 * ((kAirHu - c.air_stored) + (o.soft_tissue_hu - c.soft_stored))
                                    : o.soft_tissue_hu - slope * c.soft_stored;
    if (slope == 1.0 && std::abs(intercept) < 80) {
      intercept = 0;
      c.encoding = IntensityEncoding::Hounsfield;
    } else if (slope == 1.0 && std::abs(intercept + 1024) < 80) {
      intercept = -1024;
      c.encoding = IntensityEncoding::HounsfieldPlus1024;
    } else {
      intercept = std::round(intercept);
      c.encoding = IntensityEncoding::RawScaled;
    }
    c.slope = slope;
    c.intercept = intercept;
    c.reasons.push_back(fmt::format("air mode {} and soft-tissue mode {} ({} apart; HU are 1040 apart): {}, HU = {:.3g} * "
                                    "stored {:+.0f}", c.air_stored, c.soft_stored, c.soft_stored - c.air_stored,
                                    to_string(c.encoding), c.slope, c.intercept));
    if (c.bone_saturated)
      c.reasons.push_back(fmt::format("{:.1f} % of the voxels at the maximum {}: bone saturated",
                                      100.0 * h.count[n - 1] / h.total, h.value[n - 1]));
  }
  if (o.stored_is_hu) {
    c.slope = 1.0;
    c.intercept = 0.0;
    c.reasons.push_back("values taken as HU as given (window or rescale from the user or the file)");
  }
  SCULPTOR_CHECK(std::isfinite(c.slope) && c.slope > 0 && std::isfinite(c.intercept), NumericalError,
                 "calibrate_intensity: no usable map to HU (slope {}, intercept {})", c.slope, c.intercept);
  return c;
}

VolumeI16 apply_calibration(const VolumeI16& ct, const IntensityCalibration& c) {
  VolumeI16 out = ct;
  const bool identity = c.slope == 1.0 && c.intercept == 0.0 && !c.has_padding;
  if (identity) return out;
  const std::int16_t pad = static_cast<std::int16_t>(c.padding_stored);
  const double air = c.to_hu(c.air_stored);
  for (std::int16_t& x : out.voxels) {
    const double hu = c.has_padding && x == pad ? air : c.to_hu(x);
    x = static_cast<std::int16_t>(std::lround(std::clamp(hu, -32768.0, 32767.0)));
  }
  return out;
}

}  // namespace sculptor::volume
