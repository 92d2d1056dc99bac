// NIfTI-1 and NRRD writers. Both formats are a small fixed header before the raw voxels; the
// header is written here field by field (no Debian library writes them without pulling in ITK,
// which the reading side of the CT pipeline uses).
#include "sculptor/io/volume_io.hpp"

#include <zlib.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace {

template <class T>
void check_volume(const Volume<T>& v, const std::filesystem::path& path) {
  SCULPTOR_CHECK(v.dims.minCoeff() > 0, InvalidArgument,
                 "{}: volume dims {}x{}x{} must be positive", path.string(), v.dims.x(), v.dims.y(),
                 v.dims.z());
  SCULPTOR_CHECK(v.voxels.size() == v.num_voxels(), InvalidArgument,
                 "{}: volume holds {} voxels, dims {}x{}x{} need {}", path.string(),
                 v.voxels.size(), v.dims.x(), v.dims.y(), v.dims.z(), v.num_voxels());
  SCULPTOR_CHECK(v.spacing_mm.allFinite() && v.spacing_mm.minCoeff() > 0, InvalidArgument,
                 "{}: spacing ({}, {}, {}) mm must be positive", path.string(), v.spacing_mm.x(),
                 v.spacing_mm.y(), v.spacing_mm.z());
  SCULPTOR_CHECK(
      std::abs(v.direction.determinant() - 1.0) < 1e-6 &&
          (v.direction.transpose() * v.direction - Eigen::Matrix3d::Identity()).norm() < 1e-6,
      InvalidArgument, "{}: direction is not a rotation matrix", path.string());
}

template <class T>
std::string_view raw_bytes(const Volume<T>& v) {
  return {reinterpret_cast<const char*>(v.voxels.data()), v.voxels.size() * sizeof(T)};
}

void put(std::string& buf, std::size_t offset, const void* value, std::size_t n) {
  std::memcpy(buf.data() + offset, value, n);
}
template <class V>
void put_value(std::string& buf, std::size_t offset, V value) {
  put(buf, offset, &value, sizeof(V));
}

// NIfTI-1 single-file header (348 bytes + 4-byte extension flag), little endian.
template <class T>
std::string nifti_header(const Volume<T>& v, std::int16_t datatype) {
  std::string h(352, '\0');
  put_value<std::int32_t>(h, 0, 348);
  h[38] = 'r';  // regular
  const std::int16_t dim[8] = {3,
                               static_cast<std::int16_t>(v.dims.x()),
                               static_cast<std::int16_t>(v.dims.y()),
                               static_cast<std::int16_t>(v.dims.z()),
                               1,
                               1,
                               1,
                               1};
  put(h, 40, dim, sizeof(dim));
  put_value<std::int16_t>(h, 70, datatype);
  put_value<std::int16_t>(h, 72, static_cast<std::int16_t>(8 * sizeof(T)));
  const float pixdim[8] = {1.0f,
                           static_cast<float>(v.spacing_mm.x()),
                           static_cast<float>(v.spacing_mm.y()),
                           static_cast<float>(v.spacing_mm.z()),
                           1,
                           1,
                           1,
                           1};
  put(h, 76, pixdim, sizeof(pixdim));
  put_value<float>(h, 108, 352.0f);  // vox_offset
  put_value<float>(h, 112, 1.0f);    // scl_slope
  put_value<float>(h, 116, 0.0f);    // scl_inter
  h[123] = 2;                        // xyzt_units: mm
  const char descrip[] = "sculptor synthetic volume";
  std::memcpy(h.data() + 148, descrip, sizeof(descrip));
  put_value<std::int16_t>(h, 252, 1);  // qform_code: scanner
  put_value<std::int16_t>(h, 254, 1);  // sform_code: scanner
  const Eigen::Matrix3d R = ras_from_model() * v.direction;
  const Eigen::Vector3d t = ras_from_model() * v.origin_mm;
  Eigen::Quaterniond q(R);
  if (q.w() < 0) q.coeffs() *= -1.0;  // NIfTI keeps a >= 0 and stores b, c, d
  const float quatern[6] = {static_cast<float>(q.x()), static_cast<float>(q.y()),
                            static_cast<float>(q.z()), static_cast<float>(t.x()),
                            static_cast<float>(t.y()), static_cast<float>(t.z())};
  put(h, 256, quatern, sizeof(quatern));
  const Eigen::Matrix3d A = R * v.spacing_mm.asDiagonal();
  for (int r = 0; r < 3; ++r) {
    const float row[4] = {static_cast<float>(A(r, 0)), static_cast<float>(A(r, 1)),
                          static_cast<float>(A(r, 2)), static_cast<float>(t(r))};
    put(h, 280 + 16 * r, row, sizeof(row));
  }
  std::memcpy(h.data() + 344, "n+1\0", 4);
  return h;
}

template <class T>
void write_nifti_impl(const std::filesystem::path& path, const Volume<T>& v, bool gzip,
                      std::int16_t datatype) {
  check_volume(v, path);
  SCULPTOR_CHECK(v.dims.maxCoeff() <= 32767, InvalidArgument,
                 "{}: NIfTI-1 holds at most 32767 voxels per axis, got {}", path.string(),
                 v.dims.maxCoeff());
  std::string bytes = nifti_header(v, datatype);
  bytes.append(raw_bytes(v));
  write_bytes_atomic(path, gzip ? gzip_bytes(bytes) : bytes);
}

template <class T>
void write_nrrd_impl(const std::filesystem::path& path, const Volume<T>& v, bool gzip,
                     const char* type) {
  check_volume(v, path);
  const Eigen::Matrix3d A = lps_from_model() * v.direction * v.spacing_mm.asDiagonal();
  const Eigen::Vector3d o = lps_from_model() * v.origin_mm;
  std::string header = fmt::format(
      "NRRD0004\n# written by sculptor; frame: LPS (model +X = L, -Z = P, +Y = S)\ntype: {}\n"
      "dimension: 3\nspace: left-posterior-superior\nsizes: {} {} {}\n"
      "space directions: ({:.17g},{:.17g},{:.17g}) ({:.17g},{:.17g},{:.17g}) "
      "({:.17g},{:.17g},{:.17g})\n"
      "kinds: domain domain domain\nendian: little\nencoding: {}\n"
      "space origin: ({:.17g},{:.17g},{:.17g})\n\n",
      type, v.dims.x(), v.dims.y(), v.dims.z(), A(0, 0), A(1, 0), A(2, 0), A(0, 1), A(1, 1),
      A(2, 1), A(0, 2), A(1, 2), A(2, 2), gzip ? "gzip" : "raw", o.x(), o.y(), o.z());
  header += gzip ? gzip_bytes(raw_bytes(v)) : std::string(raw_bytes(v));
  write_bytes_atomic(path, header);
}

bool ends_with(const std::string& s, const char* suffix) {
  const std::size_t n = std::strlen(suffix);
  return s.size() >= n && s.compare(s.size() - n, n, suffix) == 0;
}

template <class T>
void write_volume_impl(const std::filesystem::path& path, const Volume<T>& v) {
  std::string name = path.filename().string();
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ends_with(name, ".nii.gz")) return write_nifti(path, v, true);
  if (ends_with(name, ".nii")) return write_nifti(path, v, false);
  if (ends_with(name, ".nrrd")) return write_nrrd(path, v, true);
  throw InvalidArgument(
      fmt::format("{}: unknown volume format, expected .nii, .nii.gz or .nrrd", path.string()));
}

}  // namespace

Eigen::Matrix3d ras_from_model() {
  Eigen::Matrix3d T;
  T << -1, 0, 0, 0, 0, 1, 0, 1, 0;
  return T;
}

Eigen::Matrix3d lps_from_model() {
  Eigen::Matrix3d T;
  T << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  return T;
}

std::string gzip_bytes(std::string_view bytes, int level) {
  z_stream zs{};
  SCULPTOR_CHECK(deflateInit2(&zs, level, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) == Z_OK,
                 Error, "gzip: zlib initialisation failed");
  std::string out(deflateBound(&zs, static_cast<uLong>(bytes.size())) + 32, '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  zs.avail_in = static_cast<uInt>(bytes.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  const int rc = deflate(&zs, Z_FINISH);
  const std::size_t written = zs.total_out;
  deflateEnd(&zs);
  SCULPTOR_CHECK(rc == Z_STREAM_END, Error, "gzip: zlib deflate failed ({})", rc);
  out.resize(written);
  return out;
}

void write_nifti(const std::filesystem::path& path, const VolumeI16& v, bool gzip) {
  write_nifti_impl(path, v, gzip, 4);  // NIFTI_TYPE_INT16
}
void write_nifti(const std::filesystem::path& path, const VolumeU8& v, bool gzip) {
  write_nifti_impl(path, v, gzip, 2);  // NIFTI_TYPE_UINT8
}
void write_nrrd(const std::filesystem::path& path, const VolumeI16& v, bool gzip) {
  write_nrrd_impl(path, v, gzip, "short");
}
void write_nrrd(const std::filesystem::path& path, const VolumeU8& v, bool gzip) {
  write_nrrd_impl(path, v, gzip, "uchar");
}
void write_volume(const std::filesystem::path& path, const VolumeI16& v) {
  write_volume_impl(path, v);
}
void write_volume(const std::filesystem::path& path, const VolumeU8& v) {
  write_volume_impl(path, v);
}

}  // namespace sculptor::io
