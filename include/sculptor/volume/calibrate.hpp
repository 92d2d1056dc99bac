#pragma once
// What the stored values of a CT mean, read from the data (issue #14 §2): calibrated HU, HU +
// 1024 stored unsigned, raw scanner values with another offset or scale (CBCT grey values),
// or an 8-bit windowed export (a soft-tissue window with bone saturated, a bone window, the
// full range). Air, soft tissue and bone levels come from the histogram (its peaks and the
// saturation plateaus at its ends); a map stored -> HU puts the volume on the Hounsfield scale
// the segmentation reasons in, and the report says what was inferred and why.
//
// The map is affine, HU = slope * stored + intercept, fixed by two anchors:
//  * air resolved (not clipped): air -> -1000 HU, soft tissue -> +40 HU (the soft-tissue mode of
//    a head CT is brain and muscle, 30-50 HU); a slope within 10 % of 1 is snapped to 1 and the
//    intercept to -1024 or 0 when that close (the two common integer encodings);
//  * air clipped (8-bit windows, where air and fat are both grey 0): soft tissue -> +40 HU and
//    the width of the stored range taken as the usual window width, 400 HU for a soft-tissue
//    window (bone saturated at the top) and 2000 HU for a bone window (not saturated). These
//    are the presets of head CT viewers, an assumption the report names.
#include <string>
#include <vector>

#include "sculptor/core/volume.hpp"

namespace sculptor::volume {

enum class IntensityEncoding {
  Hounsfield,         // air near -1000
  HounsfieldPlus1024, // unsigned export: air near 0, soft tissue near 1064
  RawScaled,          // another offset and/or scale (raw scanner values, CBCT grey values)
  Window8BitSoftTissue,  // 8 bit (<= 256 levels), bone saturated at the top
  Window8BitBone,        // 8 bit, air clipped at the bottom, bone resolved
  Window8BitFull,        // 8 bit, air and bone both resolved
};
const char* to_string(IntensityEncoding e);

struct CalibrateOptions {
  // The stored values are already HU (the user gave the window of an 8-bit stack, or the
  // reader applied a DICOM rescale): no map is inferred, only clipping and saturation.
  bool stored_is_hu = false;
  double soft_tissue_hu = 40.0;              // anchor: soft-tissue mode of a head CT
  double soft_window_width_hu = 400.0;       // W400 L40, the common soft-tissue preset
  double bone_window_width_hu = 2000.0;      // W2000 L400-500, the common bone preset
  void validate() const;
};

struct IntensityCalibration {
  IntensityEncoding encoding = IntensityEncoding::Hounsfield;
  double slope = 1.0, intercept = 0.0;  // HU = slope * stored + intercept
  // Levels in stored units (the histogram's): air (or the bottom clip), soft tissue mode, and
  // bone (cortical mode, or the saturation value when bone is saturated).
  double air_stored = 0, soft_stored = 0, bone_stored = 0;
  double min_stored = 0, max_stored = 0;
  int distinct_values = 0;
  bool air_clipped = false;     // a plateau at the minimum holds air (and fat)
  bool bone_saturated = false;  // a plateau at the maximum holds all bone
  double padding_stored = 0;    // a plateau below air (outside the scanner's circular field)
  bool has_padding = false;
  std::vector<std::string> reasons;  // what was inferred and why, in words
  double to_hu(double stored) const { return slope * stored + intercept; }
};

// Throws InvalidArgument for an empty volume, NumericalError for a constant one.
IntensityCalibration calibrate_intensity(const VolumeI16& ct, const CalibrateOptions& options = {});

// The volume on the HU scale (values rounded, clamped to int16); padding becomes air.
VolumeI16 apply_calibration(const VolumeI16& ct, const IntensityCalibration& calibration);

}  // namespace sculptor::volume
