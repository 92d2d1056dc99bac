#pragma once
// The ITK side of read_volume, with no Eigen in its interface: ITK 5.2 bundles its own Eigen 3.3
// (itkeigen), which cannot share a translation unit with the system Eigen 3.4 the project uses.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "sculptor/volume/dicom_series.hpp"

namespace sculptor::volume::detail {

struct ItkReadOptions {
  std::array<double, 3> spacing_mm{0, 0, 0};  // all > 0: overrides the file's spacing
  double window_low_hu = -1000, window_high_hu = 2000;  // 8-bit slice stacks
  std::uint64_t max_bytes = std::uint64_t{4} << 30;
  std::string series;  // DICOM folder: a SeriesInstanceUID or a 0-based index; empty = default
};

// How a DICOM slice stack became a grid (slice_stack.hpp).
struct SliceStackReport {
  double tilt_deg = 0;            // angle between the slice normal and the slice positions' line
  bool resampled = false;         // tilted or unevenly spaced: resampled onto a regular grid
  double min_gap_mm = 0, max_gap_mm = 0;  // between neighbouring slices along the normal
  double spacing_mm = 0;          // output spacing along the normal
  int large_gap_slices = 0;       // output slices interpolated across a gap > 3x spacing_mm
};

// A volume as ITK reports it: LPS world, voxel values already in HU (float).
struct RawVolume {
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1}, origin{0, 0, 0};
  std::array<double, 9> direction{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major; columns = i, j, k axes
  std::vector<float> voxels;
  std::string format, pixel_type;
  double rescale_slope = 1, rescale_intercept = 0;
  int files = 1;
  // DICOM folders: the series read, all series found, the stack's geometry and what was
  // skipped or resampled.
  std::string series_uid, series_description;
  std::vector<SeriesSummary> series;
  SliceStackReport stack;
  std::vector<std::string> warnings;
};

RawVolume itk_read(const std::filesystem::path& path, const ItkReadOptions& options);

// The image series under a DICOM folder (recursive; a DICOMDIR file stands for its folder).
std::vector<SeriesSummary> itk_list_dicom_series(const std::filesystem::path& path);

}  // namespace sculptor::volume::detail
