#pragma once
// Reading CT volumes (ITK 5.2 + GDCM): a DICOM folder (recursive, several series, a DICOMDIR,
// files without extension), NIfTI (.nii, .nii.gz), NRRD
// (.nrrd, .nhdr with detached data, either endianness, raw or gzip), MetaImage (.mhd, .mha) and
// PNG/TIFF slice stacks (a folder of images, or one multi-page TIFF) with a given spacing.
//
// Frames: ITK reports every format in DICOM patient coordinates LPS (x -> patient's left,
// y -> posterior, z -> superior), whatever the file stores (NIfTI's RAS is converted by ITK).
// We convert to the model frame (DESIGN.md §2: +X subject's left, +Y up, +Z forward) by
//     p_model = M p_LPS,   M = [[1,0,0],[0,0,1],[0,-1,0]]   (x = L, y = S, z = -P = A),
// i.e. M = io::lps_from_model()^T; the volume's direction becomes M * D_LPS and its origin
// M * o_LPS. A standard axial scan then has direction core::axial_direction(). Voxel order is
// kept as stored (no resampling), so the volume is exactly the file's grid, except for DICOM
// slice stacks with a gantry tilt or uneven gaps: those are resampled onto a regular grid with
// axes row, column, slice normal (as dcm2niix and 3D Slicer do; VolumeInfo says so).
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "sculptor/core/volume.hpp"
#include "sculptor/volume/dicom_series.hpp"

namespace sculptor::volume {

struct ReadVolumeOptions {
  // Slice stacks (PNG/TIFF): voxel spacing in mm; required (images carry none). Also overrides
  // the spacing of any other format when all three are > 0.
  Eigen::Vector3d spacing_mm = Eigen::Vector3d::Zero();
  // 8-bit slice stacks are windowed images: HU = window_low + value / 255 * (high - low).
  // The default is a common bone/soft-tissue window of public CT samples.
  double window_low_hu = -1000.0;
  double window_high_hu = 2000.0;
  // Refuse volumes whose declared voxel data exceeds this many bytes (before reading them).
  std::uint64_t max_bytes = std::uint64_t{4} << 30;  // 4 GiB
  // DICOM folders with several series: a SeriesInstanceUID, or a 0-based index N into
  // list_dicom_series(). Empty: the largest axial CT series (SeriesSummary::is_default).
  std::string series;
};

// What was read besides the voxels (for report.json).
struct VolumeInfo {
  std::string format;  // "dicom", "nifti", "nrrd", "metaimage", "png-stack", "tiff-stack", ...
  std::string pixel_type;  // stored component type as ITK reports it
  double rescale_slope = 1.0, rescale_intercept = 0.0;  // DICOM; 1/0 elsewhere
  int files = 1;                                        // files read (slices for DICOM/PNG)
  // DICOM folders: the series read and all series found (list_dicom_series order).
  std::string series_uid, series_description;
  std::vector<SeriesSummary> series;
  // DICOM slice stacks: the tilt of the slice positions' line against the slice normal, and
  // whether tilt or uneven gaps (relative spread > 1 %) made us resample onto a regular grid
  // (spacing along the normal = the smallest gap, not below the in-plane spacing).
  double tilt_deg = 0;
  bool resampled = false;
  double min_gap_mm = 0, max_gap_mm = 0;  // between neighbouring slices along the normal
  double slice_spacing_mm = 0;            // the output grid's spacing along the normal
  int large_gap_slices = 0;               // output slices interpolated across gaps > 3x that
  // What a reader should know: other series left out, files skipped, resampling done.
  std::vector<std::string> warnings;
};

// Reads a volume and converts it to int16 HU in the model frame. Throws IoError (missing,
// unreadable), FormatError (truncated data, duplicate DICOM slice positions, zero/negative
// spacing, empty volume, declared size > max_bytes, values outside int16 after rescale) or
// InvalidArgument (unknown extension, slice stack without spacing, no such series), each
// naming the file. Files in a DICOM folder that are clearly not DICOM are skipped (a warning).
VolumeI16 read_volume(const std::filesystem::path& path, const ReadVolumeOptions& options = {},
                      VolumeInfo* info = nullptr);

// The image series under a DICOM folder (or a DICOMDIR's folder), searched recursively: by
// SeriesInstanceUID, split by slice size and orientation; ordered by series number, then UID.
std::vector<SeriesSummary> list_dicom_series(const std::filesystem::path& dir);

// Model frame <- LPS (see above).
Eigen::Matrix3d model_from_lps();

}  // namespace sculptor::volume
