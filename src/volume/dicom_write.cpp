// DICOM series writer on GDCM 3.0 (Debian libgdcm-dev): GDCM encodes the files (meta header,
// transfer syntax, value representations); this file only fills in the CT attributes.
#include "sculptor/volume/dicom.hpp"

#include <gdcmAttribute.h>
#include <gdcmDICOMDIRGenerator.h>
#include <gdcmImage.h>
#include <gdcmImageWriter.h>
#include <gdcmMediaStorage.h>
#include <gdcmUIDGenerator.h>
#include <gdcmWriter.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/volume_io.hpp"

namespace sculptor::volume {
namespace {

// One attribute through gdcm::Attribute (which knows the tag's VR and pads the value).
template <std::uint16_t G, std::uint16_t E, class V>
void put(gdcm::DataSet& ds, const V& value) {
  gdcm::Attribute<G, E> a;
  a.SetValue(value);
  ds.Replace(a.GetAsDataElement());
}

}  // namespace

int write_dicom_series(const std::filesystem::path& dir, const VolumeI16& ct,
                       const DicomSeriesOptions& o) {
  SCULPTOR_CHECK(ct.dims.minCoeff() > 0 && ct.voxels.size() == ct.num_voxels(), InvalidArgument,
                 "write_dicom_series {}: empty or inconsistent volume ({}x{}x{})", dir.string(),
                 ct.dims.x(), ct.dims.y(), ct.dims.z());
  SCULPTOR_CHECK(ct.spacing_mm.allFinite() && ct.spacing_mm.minCoeff() > 0, InvalidArgument,
                 "write_dicom_series {}: spacing must be positive", dir.string());
  SCULPTOR_CHECK(o.slice_offsets_mm.empty() || o.slice_offsets_mm.size() == static_cast<std::size_t>(ct.dims.z()),
                 InvalidArgument, "write_dicom_series {}: {} slice offsets for {} slices", dir.string(),
                 o.slice_offsets_mm.size(), ct.dims.z());
  SCULPTOR_CHECK(std::isfinite(o.gantry_tilt_deg) && std::abs(o.gantry_tilt_deg) < 60, InvalidArgument,
                 "write_dicom_series {}: gantry tilt {} degrees (expected |tilt| < 60)", dir.string(),
                 o.gantry_tilt_deg);
  SCULPTOR_CHECK(std::isfinite(o.rescale_slope) && o.rescale_slope > 0 &&
                     std::isfinite(o.rescale_intercept),
                 InvalidArgument, "write_dicom_series {}: rescale slope must be > 0 (got {})",
                 dir.string(), o.rescale_slope);
  const Eigen::Matrix3d L = io::lps_from_model();
  const Eigen::Vector3d row = (L * ct.direction.col(0)).normalized();
  const Eigen::Vector3d col = (L * ct.direction.col(1)).normalized();
  const Eigen::Vector3d dk = L * ct.direction.col(2);
  const bool reversed = row.cross(col).dot(dk) < 0;  // k against the slice normal
  // Stored values first (all or nothing: no half-written series for a value that does not fit).
  std::vector<std::int16_t> stored(ct.voxels.size());
  for (std::size_t i = 0; i < stored.size(); ++i) {
    const double s = std::round((ct.voxels[i] - o.rescale_intercept) / o.rescale_slope);
    SCULPTOR_CHECK(s >= -32768 && s <= 32767, NumericalError,
                   "write_dicom_series {}: voxel {} ({} HU) does not fit int16 with slope {} and "
                   "intercept {}",
                   dir.string(), i, ct.voxels[i], o.rescale_slope, o.rescale_intercept);
    stored[i] = static_cast<std::int16_t>(s);
  }
  std::filesystem::create_directories(dir);
  gdcm::UIDGenerator uid;
  const std::string study = o.study_uid.empty() ? uid.Generate() : o.study_uid;
  const std::string series = o.series_uid.empty() ? uid.Generate() : o.series_uid;
  const std::string frame = uid.Generate();
  const std::size_t slice_voxels = static_cast<std::size_t>(ct.dims.x()) * ct.dims.y();
  for (int f = 0; f < ct.dims.z(); ++f) {
    const int k = reversed ? ct.dims.z() - 1 - f : f;
    gdcm::ImageWriter w;
    gdcm::Image& im = w.GetImage();
    im.SetNumberOfDimensions(3);  // with one frame: the third origin coordinate is kept
    im.SetDimension(0, static_cast<unsigned>(ct.dims.x()));
    im.SetDimension(1, static_cast<unsigned>(ct.dims.y()));
    im.SetDimension(2, 1);
    im.SetPixelFormat(gdcm::PixelFormat::INT16);
    im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
    im.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
    im.SetSpacing(0, ct.spacing_mm.x());
    im.SetSpacing(1, ct.spacing_mm.y());
    im.SetSpacing(2, ct.spacing_mm.z());
    Eigen::Vector3d first = ct.world(0, 0, k);
    if (!o.slice_offsets_mm.empty() || o.gantry_tilt_deg != 0) {
      const double offset = o.slice_offsets_mm.empty() ? k * ct.spacing_mm.z() : o.slice_offsets_mm[k];
      first = ct.origin_mm + offset * ct.direction.col(2) +
              offset * std::tan(o.gantry_tilt_deg * M_PI / 180.0) * ct.direction.col(1);
    }
    const Eigen::Vector3d pos = L * first;
    const double origin[3] = {pos.x(), pos.y(), pos.z()};
    im.SetOrigin(origin);
    const double cosines[6] = {row.x(), row.y(), row.z(), col.x(), col.y(), col.z()};
    im.SetDirectionCosines(cosines);
    im.SetSlope(o.rescale_slope);
    im.SetIntercept(o.rescale_intercept);
    gdcm::DataElement pixels(gdcm::Tag(0x7fe0, 0x0010));
    pixels.SetByteValue(reinterpret_cast<const char*>(stored.data() + static_cast<std::size_t>(k) * slice_voxels),
                        static_cast<std::uint32_t>(slice_voxels * sizeof(std::int16_t)));
    im.SetDataElement(pixels);

    gdcm::DataSet& ds = w.GetFile().GetDataSet();
    const std::string sop = uid.Generate();
    put<0x0008, 0x0016>(ds, gdcm::MediaStorage::GetMSString(gdcm::MediaStorage::CTImageStorage));
    put<0x0008, 0x0018>(ds, sop.c_str());  // SOP instance
    put<0x0008, 0x0060>(ds, "CT");
    put<0x0008, 0x103e>(ds, o.series_description.c_str());
    put<0x0010, 0x0010>(ds, o.patient_name.c_str());
    put<0x0010, 0x0020>(ds, o.patient_id.c_str());
    put<0x0020, 0x000d>(ds, study.c_str());
    put<0x0020, 0x000e>(ds, series.c_str());
    put<0x0020, 0x0052>(ds, frame.c_str());  // frame of reference
    put<0x0020, 0x0011>(ds, 1);              // series number
    put<0x0020, 0x0013>(ds, f + 1);          // instance number
    put<0x0018, 0x0050>(ds, ct.spacing_mm.z());  // slice thickness
    put<0x0018, 0x0088>(ds, ct.spacing_mm.z());  // spacing between slices
    put<0x0020, 0x1041>(ds, pos.dot(row.cross(col)));  // slice location along the normal
    if (o.gantry_tilt_deg != 0) put<0x0018, 0x1120>(ds, o.gantry_tilt_deg);

    std::ostringstream bytes(std::ios::binary);
    w.SetStream(bytes);
    SCULPTOR_CHECK(w.Write(), IoError, "write_dicom_series {}: GDCM could not encode slice {}",
                   dir.string(), f);
    write_bytes_atomic(dir / fmt::format("{}{:04d}{}", o.file_prefix, f, o.file_extension), bytes.str());
  }
  return ct.dims.z();
}

void write_dicomdir(const std::filesystem::path& root) {
  namespace fs = std::filesystem;
  std::vector<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file() && e.path().filename() != "DICOMDIR") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  SCULPTOR_CHECK(!files.empty(), IoError, "write_dicomdir {}: no files under the folder", root.string());
  gdcm::DICOMDIRGenerator gen;
  gen.SetFilenames(files);
  gen.SetRootDirectory(root.string());
  gen.SetDescriptor("SCULPTOR");
  SCULPTOR_CHECK(gen.Generate(), IoError,
                 "write_dicomdir {}: GDCM could not index the files (Explicit VR Little Endian, upper-case "
                 "path components of at most 8 characters?)",
                 root.string());
  gdcm::Writer w;
  w.SetFile(gen.GetFile());
  std::ostringstream bytes(std::ios::binary);
  w.SetStream(bytes);
  SCULPTOR_CHECK(w.Write(), IoError, "write_dicomdir {}: GDCM could not encode the DICOMDIR", root.string());
  write_bytes_atomic(root / "DICOMDIR", bytes.str());
}

}  // namespace sculptor::volume
