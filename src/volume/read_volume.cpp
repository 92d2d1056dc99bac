#include "sculptor/volume/read_volume.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "volume/itk_read.hpp"

namespace sculptor::volume {

Eigen::Matrix3d model_from_lps() {
  Eigen::Matrix3d m;
  m << 1, 0, 0,  //
      0, 0, 1,   //
      0, -1, 0;
  return m;
}

VolumeI16 read_volume(const std::filesystem::path& path, const ReadVolumeOptions& o,
                      VolumeInfo* info) {
  detail::ItkReadOptions io;
  for (int a = 0; a < 3; ++a) io.spacing_mm[a] = o.spacing_mm(a);
  io.window_low_hu = o.window_low_hu;
  io.window_high_hu = o.window_high_hu;
  io.max_bytes = o.max_bytes;
  io.series = o.series;
  detail::RawVolume raw = detail::itk_read(path, io);
  VolumeI16 v;
  Eigen::Matrix3d d;
  Eigen::Vector3d origin;
  for (int r = 0; r < 3; ++r) {
    v.dims(r) = raw.dims[r];
    v.spacing_mm(r) = raw.spacing[r];
    origin(r) = raw.origin[r];
    for (int c = 0; c < 3; ++c) d(r, c) = raw.direction[3 * r + c];
  }
  SCULPTOR_CHECK(d.allFinite() && std::abs(std::abs(d.determinant()) - 1.0) < 1e-3, FormatError,
                 "{}: direction matrix is not a rotation (|det| = {})", path.string(),
                 std::abs(d.determinant()));
  const Eigen::Matrix3d m = model_from_lps();
  v.direction = m * d;
  v.origin_mm = m * origin;
  v.voxels.resize(raw.voxels.size());
  for (std::size_t i = 0; i < raw.voxels.size(); ++i)
    v.voxels[i] = static_cast<std::int16_t>(
        std::lround(std::clamp(static_cast<double>(raw.voxels[i]), -32768.0, 32767.0)));
  if (info) {
    info->format = raw.format;
    info->pixel_type = raw.pixel_type;
    info->rescale_slope = raw.rescale_slope;
    info->rescale_intercept = raw.rescale_intercept;
    info->files = raw.files;
    info->series_uid = raw.series_uid;
    info->series_description = raw.series_description;
    info->series = raw.series;
    info->tilt_deg = raw.stack.tilt_deg;
    info->resampled = raw.stack.resampled;
    info->min_gap_mm = raw.stack.min_gap_mm;
    info->max_gap_mm = raw.stack.max_gap_mm;
    info->slice_spacing_mm = raw.stack.spacing_mm;
    info->large_gap_slices = raw.stack.large_gap_slices;
    info->warnings = raw.warnings;
  }
  return v;
}

std::vector<SeriesSummary> list_dicom_series(const std::filesystem::path& dir) {
  return detail::itk_list_dicom_series(dir);
}

}  // namespace sculptor::volume
