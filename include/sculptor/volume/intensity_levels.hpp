#pragma once
// Step 1 of segment_ct (segment.hpp): the CT on the Hounsfield scale and in the model frame, and
// the intensity levels the masks and surfaces use. The histogram gives the air, soft-tissue and
// cortical-bone peaks and the bone threshold (Otsu on the part above soft tissue); the
// iso-levels lie halfway between peaks, where a blurred step edge lies.
//
//   const PreparedCt c = prepare_ct(ct, options);       // calibrated, oriented, levels
//   const HistogramPeaks p = histogram_peaks(c.hu.voxels);
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sculptor/core/volume.hpp"
#include "sculptor/volume/calibrate.hpp"
#include "sculptor/volume/segment.hpp"

namespace sculptor::volume {

// Modes of the histogram (smoothed by a Gaussian of sigma 8 HU) in fixed ranges: air in
// [-1024, -600] HU, soft tissue in [-250, 250] HU; Otsu's threshold on the part above soft
// tissue + 150 HU (above its noise and the fat / muscle spread), and the cortical peak, the mode
// of Otsu's upper class below min(2400, soft + 2200) HU (enamel, metal). Otsu and cortical are
// NaN when nothing lies above soft tissue.
struct HistogramPeaks {
  double air_hu = 0, soft_tissue_hu = 0, cortical_hu = 0, otsu_hu = 0;
  std::vector<std::string> warnings;  // no air in the volume (air taken as -1000 HU)
};
HistogramPeaks histogram_peaks(const std::vector<std::int16_t>& hu);

struct IntensityLevels {
  double air_peak_hu = 0, soft_peak_hu = 0, cortical_peak_hu = 0;
  double bone_threshold_hu = 0;  // hysteresis: a bone piece has a voxel at least this bright
  double bone_iso_hu = 0;        // bone mask and bone surfaces
  double skin_iso_hu = 0;        // skin mask and surface
};

// The levels of a CT on the HU scale from its peaks and SegmentOptions' overrides (non-zero
// values win). With a calibration, its air and soft-tissue levels replace the histogram's (they
// hold where the fixed HU ranges do not: clipped air), and with bone saturated the cortical peak
// is the saturation value and the bone iso the last level below it.
IntensityLevels intensity_levels(const HistogramPeaks& peaks,
                                 const IntensityCalibration* calibration,
                                 const SegmentOptions& options);

struct PreparedCt {
  VolumeI16 hu;                      // HU, in the model frame decided from the anatomy
  IntensityCalibration calibration;  // the identity map when SegmentOptions::calibrate is off
  IntensityLevels levels;
  nlohmann::json intensity, orientation;  // SegmentReport's: what was inferred, and why
  std::vector<std::string> warnings;
};

// Calibration (SegmentOptions::calibrate, calibrate.hpp), levels, orientation from the anatomy
// (SegmentOptions::orient_from_anatomy, orient.hpp). Throws NumericalError for a constant
// volume, one without tissue above the skin iso (all air) or without bone (nothing above soft
// tissue).
PreparedCt prepare_ct(const VolumeI16& ct, const SegmentOptions& options);

}  // namespace sculptor::volume
