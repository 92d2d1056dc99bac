#pragma once
// Reading CT volumes (ITK 5.2 + GDCM): a DICOM series folder, NIfTI (.nii, .nii.gz), NRRD
// (.nrrd, .nhdr with detached data, either endianness, raw or gzip), MetaImage (.mhd, .mha) and
// PNG/TIFF slice stacks (a folder of images, or one multi-page TIFF) with a given spacing.
//
// Frames: ITK reports every format in DICOM patient coordinates LPS (x -> patient's left,
// y -> posterior, z -> superior), whatever the file stores (NIfTI's RAS is converted by ITK).
// We convert to the model frame (DESIGN.md §2: +X subject's left, +Y up, +Z forward) by
//     p_model = M p_LPS,   M = [[1,0,0],[0,0,1],[0,-1,0]]   (x = L, y = S, z = -P = A),
// i.e. M = io::lps_from_model()^T; the volume's direction becomes M * D_LPS and its origin
// M * o_LPS. A standard axial scan then has direction core::axial_direction(). Voxel order is
// kept as stored (no resampling), so the volume is exactly the file's grid.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>

#include "sculptor/core/volume.hpp"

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
};

// What was read besides the voxels (for report.json).
struct VolumeInfo {
  std::string format;  // "dicom", "nifti", "nrrd", "metaimage", "png-stack", "tiff-stack", ...
  std::string pixel_type;  // stored component type as ITK reports it
  double rescale_slope = 1.0, rescale_intercept = 0.0;  // DICOM; 1/0 elsewhere
  int files = 1;                                        // files read (slices for DICOM/PNG)
};

// Reads a volume and converts it to int16 HU in the model frame. Throws IoError (missing,
// unreadable), FormatError (truncated data, mixed DICOM series, zero/negative spacing, empty
// volume, declared size > max_bytes, values outside int16 after rescale) or InvalidArgument
// (unknown extension, slice stack without spacing), each naming the file.
VolumeI16 read_volume(const std::filesystem::path& path, const ReadVolumeOptions& options = {},
                      VolumeInfo* info = nullptr);

// Model frame <- LPS (see above).
Eigen::Matrix3d model_from_lps();

}  // namespace sculptor::volume
