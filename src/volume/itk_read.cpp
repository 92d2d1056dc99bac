// Volume reading with ITK 5.2 (GDCM for DICOM). ITK headers stay in this file (compile time).
#include "volume/itk_read.hpp"

#include <itkGDCMImageIO.h>
#include <itkGDCMSeriesFileNames.h>
#include <itkImage.h>
#include <itkImageFileReader.h>
#include <itkImageSeriesReader.h>
#include <itkMetaDataObject.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>
#include <itkPNGImageIO.h>
#include <itkTIFFImageIO.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <cstring>
#include <limits>
#include <sstream>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::volume::detail {
namespace fs = std::filesystem;
namespace {

using FloatImage = itk::Image<float, 3>;

std::string itk_message(const itk::ExceptionObject& e) {
  std::string m = e.GetDescription();
  m.erase(std::remove(m.begin(), m.end(), '\n'), m.end());
  return m;
}

// "name.nii.gz" -> ".nii.gz", else the lower-case last extension.
std::string volume_extension(const fs::path& p) {
  std::string name = p.filename().string();
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (name.size() > 7 && name.ends_with(".nii.gz")) return ".nii.gz";
  std::string ext = lower_extension(p);
  ext.insert(ext.begin(), '.');
  return ext;
}

itk::ImageIOBase::Pointer io_for_extension(const fs::path& path, std::string& format) {
  const std::string ext = volume_extension(path);
  if (ext == ".nii" || ext == ".nii.gz") {
    format = "nifti";
    return itk::NiftiImageIO::New().GetPointer();
  }
  if (ext == ".nrrd" || ext == ".nhdr") {
    format = "nrrd";
    return itk::NrrdImageIO::New().GetPointer();
  }
  if (ext == ".mhd" || ext == ".mha") {
    format = "metaimage";
    return itk::MetaImageIO::New().GetPointer();
  }
  if (ext == ".dcm") {
    format = "dicom";
    return itk::GDCMImageIO::New().GetPointer();
  }
  if (ext == ".tif" || ext == ".tiff") {
    format = "tiff-stack";
    return itk::TIFFImageIO::New().GetPointer();
  }
  if (ext == ".png") {
    format = "png-stack";
    return itk::PNGImageIO::New().GetPointer();
  }
  throw InvalidArgument(fmt::format(
      "{}: unknown volume extension '{}' (expected a DICOM folder, .nii, .nii.gz, .nrrd, .nhdr, "
      ".mhd, .mha, .dcm, .png/.tif slice folder or a multi-page .tif)",
      path.string(), ext));
}

// Checks what the header declares before any voxel is read.
void check_header(const fs::path& path, itk::ImageIOBase& io, std::size_t slices,
                  const ItkReadOptions& o, bool need_spacing) {
  const unsigned nd = io.GetNumberOfDimensions();
  SCULPTOR_CHECK(nd >= 2 && nd <= 3, FormatError, "{}: {} dimensions (expected a 2D slice or 3D volume)",
                 path.string(), nd);
  std::uint64_t voxels = slices;
  for (unsigned d = 0; d < nd; ++d) voxels *= io.GetDimensions(d);
  SCULPTOR_CHECK(voxels > 0, FormatError, "{}: empty volume (a size is 0)", path.string());
  const std::uint64_t bytes = voxels * io.GetComponentSize() * io.GetNumberOfComponents();
  SCULPTOR_CHECK(bytes <= o.max_bytes, FormatError,
                 "{}: declared voxel data {:.2f} GiB exceeds the limit of {:.2f} GiB", path.string(),
                 static_cast<double>(bytes) / (1u << 30), static_cast<double>(o.max_bytes) / (1u << 30));
  SCULPTOR_CHECK(io.GetNumberOfComponents() == 1, FormatError,
                 "{}: {} components per voxel (expected a grayscale CT image; convert colour slices to "
                 "grayscale)", path.string(),
                 io.GetNumberOfComponents());
  if (!need_spacing)
    for (unsigned d = 0; d < nd; ++d) {
      const double s = io.GetSpacing(d);
      SCULPTOR_CHECK(std::isfinite(s) && s > 0, FormatError,
                     "{}: spacing along axis {} is {} (must be positive)", path.string(), d, s);
    }
}

// Copies ITK's image out (values scale * v + offset), checking what a header cannot.
RawVolume to_raw(const fs::path& path, FloatImage* image, const ItkReadOptions& o, double scale,
                 double offset) {
  const auto region = image->GetLargestPossibleRegion();
  RawVolume v;
  for (int a = 0; a < 3; ++a) v.dims[a] = static_cast<int>(region.GetSize()[a]);
  SCULPTOR_CHECK(v.dims[0] > 0 && v.dims[1] > 0 && v.dims[2] > 0, FormatError,
                 "{}: empty volume ({}x{}x{})", path.string(), v.dims[0], v.dims[1], v.dims[2]);
  for (int r = 0; r < 3; ++r) {
    v.origin[r] = image->GetOrigin()[r];
    v.spacing[r] = o.spacing_mm[0] > 0 && o.spacing_mm[1] > 0 && o.spacing_mm[2] > 0
                       ? o.spacing_mm[r]
                       : image->GetSpacing()[r];
    for (int c = 0; c < 3; ++c) v.direction[3 * r + c] = image->GetDirection()[r][c];
    SCULPTOR_CHECK(std::isfinite(v.spacing[r]) && v.spacing[r] > 0, FormatError,
                   "{}: spacing along axis {} is {} (must be positive)", path.string(), r,
                   v.spacing[r]);
  }
  const float* src = image->GetBufferPointer();
  const std::size_t n = static_cast<std::size_t>(v.dims[0]) * v.dims[1] * v.dims[2];
  v.voxels.resize(n);
  std::size_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float x = static_cast<float>(scale * src[i] + offset);
    bad += !std::isfinite(x);
    v.voxels[i] = x;
  }
  SCULPTOR_CHECK(bad == 0, FormatError, "{}: {} voxels are NaN or infinite", path.string(), bad);
  return v;
}

// ITK's MetaIO reads a short detached data file without complaint: compare its size with the
// header's (uncompressed data only; compressed data fails in the decoder).
void check_metaimage_data(const fs::path& path, itk::ImageIOBase& io) {
  const std::string header = read_file_bytes(path, 1 << 20);
  std::istringstream lines(header);
  std::string line, data_file;
  bool compressed = false;
  while (std::getline(lines, line)) {
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) continue;
    std::string key = line.substr(0, eq), value = line.substr(eq + 1);
    auto trim = [](std::string& t) {
      t.erase(0, t.find_first_not_of(" \t\r"));
      t.erase(t.find_last_not_of(" \t\r") + 1);
    };
    trim(key);
    trim(value);
    if (key == "CompressedData") compressed = value == "True" || value == "true";
    if (key == "ElementDataFile") data_file = value;
  }
  if (compressed || data_file.empty() || data_file == "LOCAL" || data_file == "LIST" ||
      data_file.find('%') != std::string::npos)
    return;
  const fs::path raw = path.parent_path() / data_file;
  std::error_code ec;
  const std::uintmax_t have = fs::file_size(raw, ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: ElementDataFile {} cannot be read", path.string(), raw.string());
  const std::uint64_t need = io.GetImageSizeInBytes();
  SCULPTOR_CHECK(have >= need, FormatError,
                 "{}: data file {} is truncated ({} bytes, the header declares {})", path.string(),
                 raw.string(), have, need);
}

// ITK's NIfTI reader also reads an uncompressed .nii cut in its voxel data without complaint
// (gzip fails in the decoder): the file must hold vox_offset (NIfTI-1 header byte 108, float32,
// either endianness as the header's sizeof_hdr tells) plus the declared data.
void check_nifti_data(const fs::path& path, itk::ImageIOBase& io) {
  if (path.extension() != ".nii") return;
  std::string h(112, '\0');
  {
    std::ifstream in(path, std::ios::binary);
    if (!in.read(h.data(), 112)) return;  // ITK has already refused a short header
  }
  auto u32 = [&](std::size_t at, bool swap) {
    std::uint32_t x;
    std::memcpy(&x, h.data() + at, 4);
    return swap ? __builtin_bswap32(x) : x;
  };
  const bool swap = u32(0, false) != 348;
  const std::uint32_t raw = u32(108, swap);
  float offset;
  std::memcpy(&offset, &raw, 4);
  if (!(offset >= 0) || !std::isfinite(offset)) return;
  std::error_code ec;
  const std::uintmax_t have = fs::file_size(path, ec);
  const std::uint64_t need = static_cast<std::uint64_t>(offset) + io.GetImageSizeInBytes();
  SCULPTOR_CHECK(!ec && have >= need, FormatError,
                 "{}: truncated NIfTI ({} bytes, the header declares {} from vox_offset {})", path.string(),
                 have, need, offset);
}

// Natural order: "slice2.png" before "slice10.png".
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      const std::string na = a.substr(i, i2 - i), nb = b.substr(j, j2 - j);
      const std::string sa = na.substr(std::min(na.find_first_not_of('0'), na.size()));
      const std::string sb = nb.substr(std::min(nb.find_first_not_of('0'), nb.size()));
      if (sa.size() != sb.size()) return sa.size() < sb.size();
      if (sa != sb) return sa < sb;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

// Structural check of one DICOM file before GDCM reads it: GDCM 3.0.21 (Debian) stops on an
// assert (abort) for files cut inside their header or data set, and reads a file cut inside
// its pixel data without complaint. This walks the element stream (preamble, "DICM", the
// explicit-VR meta group, then the data set in its transfer syntax: explicit or implicit VR,
// little or big endian; sequences and items are entered, encapsulated pixel fragments skipped)
// and checks that every element's value lies inside the file. It decodes no values but the
// transfer syntax UID. Deflated data sets are not walked. Throws FormatError naming the file.
void check_dicom_structure(const fs::path& file) {
  const std::string b = read_file_bytes(file);
  const std::size_t n = b.size();
  auto u16 = [&](std::size_t at, bool big) {
    const auto x = static_cast<unsigned>(static_cast<unsigned char>(b[at])), y = static_cast<unsigned>(static_cast<unsigned char>(b[at + 1]));
    return big ? (x << 8) | y : x | (y << 8);
  };
  auto u32 = [&](std::size_t at, bool big) {
    const std::uint32_t lo = u16(at, big), hi = u16(at + 2, big);
    return big ? (lo << 16) | hi : lo | (hi << 16);
  };
  auto fail = [&](std::size_t at, const std::string& what) {
    throw FormatError(fmt::format("{}: truncated or corrupt DICOM file ({} at byte {} of {})",
                                  file.string(), what, at, n));
  };
  std::size_t pos = 0;
  if (n >= 132 && b.compare(128, 4, "DICM") == 0) pos = 132;
  else if (!(n >= 8 && (u16(0, false) == 0x0008 || u16(0, false) == 0x0002)))
    fail(0, "no DICM prefix and no group 0002/0008 element at the start");
  bool explicit_vr = pos == 132, big = false, in_meta = pos == 132, deflated = false, encapsulated = false;
  bool rows = false, pixels = false;  // an image (Rows given) must end with its pixel data
  std::string syntax;
  static const std::string long_vrs = "OBODOFOLOVOWSQSVUCURUTUNUV";
  while (pos < n) {
    if (in_meta && (pos + 2 > n || u16(pos, false) != 0x0002)) {  // end of the meta group
      in_meta = false;
      while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
      explicit_vr = syntax != "1.2.840.10008.1.2";
      big = syntax == "1.2.840.10008.1.2.2";
      deflated = syntax == "1.2.840.10008.1.2.1.99";
      if (deflated) return;
      continue;
    }
    if (pos + 8 > n) fail(pos, "element header cut");
    const bool be = big && !in_meta;
    const unsigned group = u16(pos, be), elem = u16(pos + 2, be);
    std::uint64_t len;
    std::size_t header = 8;
    if (group == 0xFFFE) {  // item / delimiters: no VR in any syntax
      len = u32(pos + 4, be);
      if (elem == 0xE000 && encapsulated && len != 0xFFFFFFFFu) {
        if (pos + 8 + len > n) fail(pos, "pixel data fragment runs past the end");
        pos += 8 + len;
        continue;
      }
      if (elem == 0xE0DD) encapsulated = false;
      pos += 8;  // enter the item (its elements follow)
      continue;
    }
    bool descend = false;
    if (explicit_vr || in_meta) {
      const std::string vr = b.substr(pos + 4, 2);
      bool is_long = false;
      for (std::size_t v = 0; v + 1 < long_vrs.size(); v += 2) is_long = is_long || long_vrs.compare(v, 2, vr) == 0;
      if (is_long) {
        if (pos + 12 > n) fail(pos, "element header cut");
        len = u32(pos + 8, be);
        header = 12;
      } else {
        len = u16(pos + 6, be);
      }
      descend = vr == "SQ";
    } else {
      len = u32(pos + 4, be);
    }
    rows = rows || (group == 0x0028 && elem == 0x0010);
    pixels = pixels || (group == 0x7FE0 && elem == 0x0010);
    if (len == 0xFFFFFFFFu) {  // undefined length: a sequence, or encapsulated pixel data
      if (group == 0x7FE0 && elem == 0x0010) encapsulated = true;
      pos += header;
      continue;
    }
    if (descend) {  // defined-length sequence: walk its items
      pos += header;
      continue;
    }
    if (pos + header + len > n)
      fail(pos, fmt::format("element ({:04x},{:04x}) of {} bytes runs past the end", group, elem, len));
    if (in_meta && group == 0x0002 && elem == 0x0010) syntax = b.substr(pos + header, len);
    pos += header + len;
  }
  if (rows && !pixels) fail(n, "an image without its pixel data element");
}

RawVolume read_dicom_series(const fs::path& dir, const ItkReadOptions& o, RawVolume& info) {
  // Every file GDCM will scan is checked first (GDCM aborts on truncated files).
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename().string().front() != '.') check_dicom_structure(e.path());
  auto names = itk::GDCMSeriesFileNames::New();
  names->SetUseSeriesDetails(true);
  names->SetGlobalWarningDisplay(false);
  names->SetDirectory(dir.string());
  const std::vector<std::string> uids = names->GetSeriesUIDs();
  SCULPTOR_CHECK(!uids.empty(), FormatError,
                 "{}: no DICOM series found in the folder (and no .png/.tif slices)", dir.string());
  if (uids.size() > 1) {
    std::string list;
    for (const std::string& u : uids) list += (list.empty() ? "" : ", ") + u;
    throw FormatError(fmt::format(
        "{}: mixed DICOM series ({} series: {}); put one series per folder", dir.string(),
        uids.size(), list));
  }
  const std::vector<std::string> files = names->GetFileNames(uids.front());  // sorted by position
  SCULPTOR_CHECK(!files.empty(), FormatError, "{}: DICOM series has no files", dir.string());
  auto io = itk::GDCMImageIO::New();
  io->SetFileName(files.front());
  try {
    io->ReadImageInformation();
  } catch (const itk::ExceptionObject& e) {
    throw FormatError(fmt::format("{}: {}", files.front(), itk_message(e)));
  }
  check_header(dir, *io, files.size(), o, false);
  info.rescale_slope = io->GetRescaleSlope();
  info.rescale_intercept = io->GetRescaleIntercept();
  info.pixel_type = itk::ImageIOBase::GetComponentTypeAsString(io->GetInternalComponentType());
  // Slice positions along the slice normal: strictly monotonic, evenly spaced.
  if (files.size() > 1) {
    std::vector<double> pos;
    std::array<double, 3> normal{0, 0, 0};
    for (const std::string& f : files) {
      auto sio = itk::GDCMImageIO::New();
      sio->SetFileName(f);
      try {
        sio->ReadImageInformation();
      } catch (const itk::ExceptionObject& e) {
        throw FormatError(fmt::format("{}: {}", f, itk_message(e)));
      }
      SCULPTOR_CHECK(sio->GetDimensions(0) == io->GetDimensions(0) &&
                         sio->GetDimensions(1) == io->GetDimensions(1),
                     FormatError, "{}: slice size {}x{} differs from the series' {}x{}", f,
                     sio->GetDimensions(0), sio->GetDimensions(1), io->GetDimensions(0),
                     io->GetDimensions(1));
      std::array<double, 3> p, r, c;
      for (int a = 0; a < 3; ++a) {
        p[a] = sio->GetOrigin(a);
        r[a] = sio->GetDirection(0)[a];
        c[a] = sio->GetDirection(1)[a];
      }
      if (pos.empty())
        normal = {r[1] * c[2] - r[2] * c[1], r[2] * c[0] - r[0] * c[2], r[0] * c[1] - r[1] * c[0]};
      pos.push_back(normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2]);
    }
    {  // duplicates first (GDCM then falls back to name order, which reads as non-monotonic)
      std::vector<std::pair<double, std::size_t>> sorted;
      for (std::size_t s = 0; s < pos.size(); ++s) sorted.emplace_back(pos[s], s);
      std::sort(sorted.begin(), sorted.end());
      for (std::size_t s = 1; s < sorted.size(); ++s)
        SCULPTOR_CHECK(sorted[s].first - sorted[s - 1].first > 1e-3, FormatError,
                       "{}: duplicate slice position {:.3f} mm ({} and {}): two slices at one place",
                       dir.string(), sorted[s].first, files[sorted[s - 1].second], files[sorted[s].second]);
    }
    std::vector<double> gaps;
    for (std::size_t s = 1; s < pos.size(); ++s) gaps.push_back(pos[s] - pos[s - 1]);
    const double g0 = gaps.front();
    for (std::size_t s = 0; s < gaps.size(); ++s) {
      SCULPTOR_CHECK(std::abs(gaps[s]) > 1e-3, FormatError,
                     "{}: duplicate slice position {:.3f} mm ({} and {}): two slices at one place",
                     dir.string(), pos[s], files[s], files[s + 1]);
      SCULPTOR_CHECK(gaps[s] * g0 > 0, FormatError,
                     "{}: slice positions are not monotonic ({} and {} at {:.3f} and {:.3f} mm)",
                     dir.string(), files[s], files[s + 1], pos[s], pos[s + 1]);
      SCULPTOR_CHECK(std::abs(gaps[s] - g0) <= 0.01 * std::abs(g0) + 1e-3, FormatError,
                     "{}: uneven slice spacing ({:.3f} mm between {} and {}, {:.3f} mm first); "
                     "missing slices?",
                     dir.string(), gaps[s], files[s], files[s + 1], g0);
    }
  }
  using Reader = itk::ImageSeriesReader<FloatImage>;
  auto reader = Reader::New();
  reader->SetImageIO(io);
  reader->SetFileNames(files);
  try {
    reader->Update();
  } catch (const itk::ExceptionObject& e) {
    throw FormatError(fmt::format("{}: {}", dir.string(), itk_message(e)));
  }
  info.format = "dicom";
  info.files = static_cast<int>(files.size());
  // GDCMImageIO already applied slope/intercept when reading into float.
  RawVolume v = to_raw(dir, reader->GetOutput(), o, 1.0, 0.0);
  v.format = info.format;
  v.pixel_type = info.pixel_type;
  v.files = info.files;
  v.rescale_slope = info.rescale_slope;
  v.rescale_intercept = info.rescale_intercept;
  return v;
}

RawVolume read_stack(const fs::path& dir, const std::vector<std::string>& files,
                     const std::string& ext, const ItkReadOptions& o, RawVolume& info) {
  SCULPTOR_CHECK(o.spacing_mm[0] > 0 && o.spacing_mm[1] > 0 && o.spacing_mm[2] > 0, InvalidArgument,
                 "{}: a {} slice stack carries no spacing; give --spacing X,Y,Z (mm)", dir.string(),
                 ext);
  std::string format;
  itk::ImageIOBase::Pointer io = io_for_extension(files.front(), format);
  io->SetFileName(files.front());
  try {
    io->ReadImageInformation();
  } catch (const itk::ExceptionObject& e) {
    throw FormatError(fmt::format("{}: {}", files.front(), itk_message(e)));
  }
  check_header(dir, *io, files.size(), o, true);
  const bool eight_bit = io->GetComponentType() == itk::IOComponentEnum::UCHAR ||
                         io->GetComponentType() == itk::IOComponentEnum::CHAR;
  info.pixel_type = itk::ImageIOBase::GetComponentTypeAsString(io->GetComponentType());
  auto reader = itk::ImageSeriesReader<FloatImage>::New();
  reader->SetImageIO(io);
  reader->SetFileNames(files);
  try {
    reader->Update();
  } catch (const itk::ExceptionObject& e) {
    throw FormatError(fmt::format("{}: {}", dir.string(), itk_message(e)));
  }
  info.format = format;
  info.files = static_cast<int>(files.size());
  // Slice images have no patient frame: take them as axial (i left, j posterior, k superior).
  FloatImage* img = reader->GetOutput();
  FloatImage::DirectionType id;
  id.SetIdentity();
  img->SetDirection(id);
  const double scale = eight_bit ? (o.window_high_hu - o.window_low_hu) / 255.0 : 1.0;
  const double offset = eight_bit ? o.window_low_hu : 0.0;
  RawVolume v = to_raw(dir, img, o, scale, offset);
  v.format = info.format;
  v.pixel_type = info.pixel_type;
  v.files = info.files;
  return v;
}

}  // namespace

RawVolume itk_read(const fs::path& path, const ItkReadOptions& o) {
  RawVolume info;
  std::error_code ec;
  SCULPTOR_CHECK(fs::exists(path, ec), IoError, "{}: no such file or folder", path.string());
  RawVolume v;
  if (fs::is_directory(path, ec)) {
    // A folder of slice images, else a DICOM series.
    std::vector<std::string> png, tif;
    for (const auto& e : fs::directory_iterator(path)) {
      if (!e.is_regular_file()) continue;
      const std::string ext = volume_extension(e.path());
      if (ext == ".png") png.push_back(e.path().string());
      if (ext == ".tif" || ext == ".tiff") tif.push_back(e.path().string());
    }
    std::vector<std::string>& stack = png.size() >= tif.size() ? png : tif;
    if (!stack.empty()) {
      std::sort(stack.begin(), stack.end(), natural_less);
      v = read_stack(path, stack, png.size() >= tif.size() ? "PNG" : "TIFF", o, info);
    } else {
      v = read_dicom_series(path, o, info);
    }
  } else {
    std::string format;
    itk::ImageIOBase::Pointer io = io_for_extension(path, format);
    SCULPTOR_CHECK(io->CanReadFile(path.string().c_str()), FormatError,
                   "{}: not a readable {} file (bad header or magic)", path.string(), format);
    io->SetFileName(path.string());
    try {
      io->ReadImageInformation();
    } catch (const itk::ExceptionObject& e) {
      throw FormatError(fmt::format("{}: {}", path.string(), itk_message(e)));
    }
    if (format == "metaimage") check_metaimage_data(path, *io);
    if (format == "nifti") check_nifti_data(path, *io);
    const bool stack = format == "tiff-stack" || format == "png-stack";
    if (stack) {
      v = read_stack(path.parent_path(), {path.string()}, format, o, info);
    } else {
      check_header(path, *io, 1, o, o.spacing_mm[0] > 0 && o.spacing_mm[1] > 0 && o.spacing_mm[2] > 0);
      info.pixel_type = itk::ImageIOBase::GetComponentTypeAsString(io->GetComponentType());
      auto reader = itk::ImageFileReader<FloatImage>::New();
      reader->SetImageIO(io);
      reader->SetFileName(path.string());
      try {
        reader->Update();
      } catch (const itk::ExceptionObject& e) {
        throw FormatError(fmt::format("{}: {} (truncated or corrupt data?)", path.string(),
                                      itk_message(e)));
      }
      info.format = format;
      if (format == "dicom") {
        info.rescale_slope = static_cast<itk::GDCMImageIO*>(io.GetPointer())->GetRescaleSlope();
        info.rescale_intercept =
            static_cast<itk::GDCMImageIO*>(io.GetPointer())->GetRescaleIntercept();
      }
      v = to_raw(path, reader->GetOutput(), o, 1.0, 0.0);
      v.format = info.format;
      v.pixel_type = info.pixel_type;
      v.rescale_slope = info.rescale_slope;
      v.rescale_intercept = info.rescale_intercept;
    }
  }
  return v;
}

}  // namespace sculptor::volume::detail
