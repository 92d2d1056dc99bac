#pragma once
// Writing a CT volume as a DICOM series (one CT Image Storage file per slice, GDCM 3.0).
// Reading is volume::read_volume on the folder (ITK + GDCM; read_volume.hpp).
//
// Geometry: the volume is in the model frame (core/volume.hpp); DICOM patient coordinates are
// LPS, so every vector is mapped with io::lps_from_model() (x = L, y = S, z = -P):
//   ImageOrientationPatient = (L d_i, L d_j)   (row and column directions of a slice)
//   ImagePositionPatient(k) = L (origin + k s_k d_k)   (centre of the slice's first voxel)
//   PixelSpacing = (s_j, s_i) (row spacing first), SliceThickness = SpacingBetweenSlices = s_k.
// DICOM orders slices along d_i x d_j; a volume whose k axis points the other way (a
// left-handed direction matrix) is written from its last slice, so what a reader builds from
// the positions is the same grid of points (k reversed, origin at the old last slice).
// Stored pixels are int16: stored = round((HU - intercept) / slope), with RescaleSlope /
// RescaleIntercept in every file (HU = stored * slope + intercept).
#include <filesystem>
#include <string>
#include <vector>

#include "sculptor/core/volume.hpp"

namespace sculptor::volume {

struct DicomSeriesOptions {
  double rescale_slope = 1.0;         // > 0
  double rescale_intercept = -1024.0;  // stored values are HU + 1024 by default, as many scanners
  std::string patient_name = "SCULPTOR^SYNTHETIC";
  std::string patient_id = "SCULPTOR";
  std::string series_description = "sculptor synthetic CT";
  std::string study_uid{};   // empty: generated (GDCM's UID generator)
  std::string series_uid{};  // empty: generated
  std::string file_prefix = "CT";     // files are <prefix><k, 4 digits>.dcm
  std::string file_extension = ".dcm";  // "" for scanner-style names (CT0000)
  // Scanner geometries (to test readers): slice k at offset slice_offsets_mm[k] along d_k
  // instead of k s_k (empty: even), and shifted by offset * tan(gantry_tilt_deg) along d_j, as
  // a gantry tilted about the row axis writes while the table moves; GantryDetectorTilt is set.
  // The voxels are written as given: slice k's pixels are taken to lie at those positions.
  std::vector<double> slice_offsets_mm{};
  double gantry_tilt_deg = 0;
};

// Writes dir/<prefix>0000.dcm ... (dir is created), one file per slice k, each atomically.
// Returns the number of files written. Throws InvalidArgument for an empty volume, zero
// spacing or slope <= 0, and NumericalError when a voxel does not fit int16 after the rescale.
int write_dicom_series(const std::filesystem::path& dir, const VolumeI16& ct_hu,
                       const DicomSeriesOptions& options = {});

// Writes root/DICOMDIR indexing every DICOM file under root (GDCM's STD-GEN-CD generator: the
// files must be Explicit VR Little Endian, as write_dicom_series writes them, with paths of
// upper-case components of at most 8 characters, e.g. DICOM/S1/IM0001). Throws IoError when
// GDCM refuses.
void write_dicomdir(const std::filesystem::path& root);

}  // namespace sculptor::volume
