#pragma once
// Writing voxel volumes: NIfTI-1 (.nii, .nii.gz) and NRRD (.nrrd, attached header; raw or gzip).
// Reading volumes is the CT pipeline's job (ITK; issue "CT to meshes").
//
// Frames: volumes are in the model frame (core/volume.hpp). NIfTI stores RAS
// (R = -x, A = z, S = y); NRRD is written as "left-posterior-superior" (L = x, P = -z, S = y).
// Intensities are written as stored, with NIfTI scl_slope 1 / scl_inter 0 (values are HU for
// synthetic CT).
#include <filesystem>
#include <string>

#include "sculptor/core/volume.hpp"

namespace sculptor::io {

// By extension: .nii, .nii.gz, .nrrd. Atomic (temp file + rename).
void write_volume(const std::filesystem::path& path, const VolumeI16& volume);
void write_volume(const std::filesystem::path& path, const VolumeU8& volume);

void write_nifti(const std::filesystem::path& path, const VolumeI16& volume, bool gzip);
void write_nifti(const std::filesystem::path& path, const VolumeU8& volume, bool gzip);
void write_nrrd(const std::filesystem::path& path, const VolumeI16& volume, bool gzip = true);
void write_nrrd(const std::filesystem::path& path, const VolumeU8& volume, bool gzip = true);

// Model frame -> RAS and -> LPS as 3x3 matrices (for tests and other writers).
Eigen::Matrix3d ras_from_model();
Eigen::Matrix3d lps_from_model();

// gzip (RFC 1952) of bytes, with zlib.
std::string gzip_bytes(std::string_view bytes, int level = 6);

}  // namespace sculptor::io
