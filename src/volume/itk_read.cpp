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

#include <fmt/ranges.h>
#include <gdcmScanner.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <tuple>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "volume/slice_stack.hpp"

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

// A file with DICM at byte 128 (a DICOM file whatever its name).
bool has_dicm_magic(const fs::path& path) {
  std::string head(132, '\0');
  std::ifstream in(path, std::ios::binary);
  return in.read(head.data(), 132) && head.compare(128, 4, "DICM") == 0;
}

// A DICOMDIR index (named so by the standard; its images lie in the folder below it).
bool is_dicomdir(const fs::path& path) {
  std::string name = path.filename().string();
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return name == "DICOMDIR" && fs::is_regular_file(path);
}

itk::ImageIOBase::Pointer io_for_extension(const fs::path& path, std::string& format) {
  const std::string ext = volume_extension(path);
  if (ext == "." && fs::is_regular_file(path) && has_dicm_magic(path)) {  // scanners' IM00001
    format = "dicom";
    return itk::GDCMImageIO::New().GetPointer();
  }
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
// transfer syntax UID. Deflated data sets are not walked. Throws FormatError naming the file;
// returns false for a file that is clearly not DICOM (see below) and true for a sound one.
bool check_dicom_structure(const fs::path& file) {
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
  if (n >= 132 && b.compare(128, 4, "DICM") == 0) {
    pos = 132;
  } else if (!(n >= 8 && (u16(0, false) == 0x0008 || u16(0, false) == 0x0002))) {
    // Not DICOM unless its name says so or it is a preamble cut short (zeros only): those are
    // DICOM files cut, an error; anything else (notes, licences, thumbnails) is skipped.
    const std::string ext = lower_extension(file);
    const bool named = ext == "dcm" || ext == "dicom" || ext == "ima";
    const bool cut_preamble = n > 0 && n < 132 && b.find_first_not_of('\0') == std::string::npos;
    if (!named && !cut_preamble) return false;
    fail(0, "no DICM prefix and no group 0002/0008 element at the start");
  }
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
      if (deflated) return true;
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
  return true;
}

// Files under a DICOM folder (recursive, as scanners write DICOM/IM00001 next to a DICOMDIR;
// hidden entries skipped), each structurally checked; files that are clearly not DICOM are
// skipped with a warning. A DICOMDIR file stands for its folder: every image under the folder
// is found by the walk, so its directory records are not needed.
std::vector<std::string> gather_dicom_files(const fs::path& path, std::vector<std::string>& warnings) {
  const fs::path dir = fs::is_directory(path) ? path : path.parent_path();
  std::vector<std::string> files, skipped;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, fs::directory_options::skip_permission_denied, ec);
       it != fs::recursive_directory_iterator(); it.increment(ec)) {
    SCULPTOR_CHECK(!ec, IoError, "{}: cannot list the folder ({})", dir.string(), ec.message());
    const std::string name = it->path().filename().string();
    if (!name.empty() && name.front() == '.') {
      if (it->is_directory()) it.disable_recursion_pending();
      continue;
    }
    if (!it->is_regular_file()) continue;
    std::string upper = name;
    std::transform(upper.begin(), upper.end(), upper.begin(),
                   [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
    if (upper == "DICOMDIR") continue;  // the index, not an image
    if (check_dicom_structure(it->path()))
      files.push_back(it->path().string());
    else
      skipped.push_back(fs::relative(it->path(), dir).string());
  }
  std::sort(files.begin(), files.end(), natural_less);
  if (!skipped.empty()) {
    std::sort(skipped.begin(), skipped.end(), natural_less);
    std::string list;
    for (std::size_t f = 0; f < std::min<std::size_t>(skipped.size(), 5); ++f) list += (f ? ", " : "") + skipped[f];
    warnings.push_back(fmt::format("skipped {} non-DICOM file{} in {}: {}{}", skipped.size(),
                                   skipped.size() == 1 ? "" : "s", dir.string(), list,
                                   skipped.size() > 5 ? ", ..." : ""));
  }
  return files;
}

std::string trimmed(const char* s) {
  std::string t = s ? s : "";
  t.erase(t.find_last_not_of(std::string(" \0", 2)) + 1);
  t.erase(0, std::min(t.find_first_not_of(' '), t.size()));
  return t;
}

// "a\b\c" (a DS value) -> numbers; fewer than want or unparseable: empty.
std::vector<double> numbers(const char* s, std::size_t want) {
  std::vector<double> v;
  std::istringstream in(trimmed(s));
  std::string item;
  while (std::getline(in, item, '\\')) {
    try {
      v.push_back(std::stod(item));
    } catch (const std::exception&) {
      return {};
    }
  }
  return v.size() >= want ? v : std::vector<double>{};
}

struct FoundSeries {
  SeriesSummary summary;
  std::vector<std::string> files;
};

// The default pick: a CT before other modalities, axial before other orientations, then the
// most slices (what dcm2niix users expect from a head CT folder with scouts and reformats).
bool better_default(const SeriesSummary& a, const SeriesSummary& b) {
  const auto key = [](const SeriesSummary& s) {
    return std::make_tuple(s.modality == "CT", s.orientation == "axial", s.files);
  };
  return key(a) > key(b);
}

// The image series among the files: SeriesInstanceUID, split further by slice size and
// orientation (a scout series can mix three orientations). Ordered by series number, then UID.
std::vector<FoundSeries> find_series(const fs::path& path, const std::vector<std::string>& files,
                                     std::vector<std::string>& warnings) {
  const gdcm::Tag kUid(0x0020, 0x000e), kNumber(0x0020, 0x0011), kDescription(0x0008, 0x103e),
      kModality(0x0008, 0x0060), kRows(0x0028, 0x0010), kCols(0x0028, 0x0011), kPosition(0x0020, 0x0032),
      kOrientation(0x0020, 0x0037), kTilt(0x0018, 0x1120);
  gdcm::Scanner scanner;
  for (const gdcm::Tag& t : {kUid, kNumber, kDescription, kModality, kRows, kCols, kPosition, kOrientation, kTilt})
    scanner.AddTag(t);
  SCULPTOR_CHECK(scanner.Scan(files), FormatError, "{}: GDCM could not scan the DICOM files", path.string());
  std::map<std::string, FoundSeries> groups;
  std::map<std::string, std::vector<std::array<double, 3>>> positions;
  std::map<std::string, std::pair<std::array<double, 3>, std::array<double, 3>>> orientations;
  std::vector<std::string> no_image;
  for (const std::string& f : files) {
    const char* name = f.c_str();
    std::vector<double> iop = numbers(scanner.GetValue(name, kOrientation), 6);
    std::vector<double> ipp = numbers(scanner.GetValue(name, kPosition), 3);
    if (scanner.IsKey(name) && (iop.empty() || ipp.empty())) {
      // Enhanced (multi-frame) objects keep the geometry in functional group sequences, which
      // the scanner (top-level tags only) does not see: ask GDCM's image reader through ITK.
      auto io = itk::GDCMImageIO::New();
      io->SetFileName(f);
      try {
        io->ReadImageInformation();
        if (io->GetNumberOfDimensions() >= 2) {
          iop = {io->GetDirection(0)[0], io->GetDirection(0)[1], io->GetDirection(0)[2],
                 io->GetDirection(1)[0], io->GetDirection(1)[1], io->GetDirection(1)[2]};
          ipp = {io->GetOrigin(0), io->GetOrigin(1), io->GetNumberOfDimensions() > 2 ? io->GetOrigin(2) : 0.0};
        }
      } catch (const itk::ExceptionObject&) {  // not an image: reported below
      }
    }
    const int rows = std::atoi(trimmed(scanner.GetValue(name, kRows)).c_str());
    const int cols = std::atoi(trimmed(scanner.GetValue(name, kCols)).c_str());
    const std::string uid = trimmed(scanner.GetValue(name, kUid));
    if (!scanner.IsKey(name) || rows <= 0 || cols <= 0 || iop.empty() || ipp.empty() || uid.empty()) {
      no_image.push_back(fs::path(f).filename().string());
      continue;
    }
    const std::string key = fmt::format("{}|{}x{}|{:.3f}", uid, cols, rows, fmt::join(iop.begin(), iop.begin() + 6, ","));
    FoundSeries& g = groups[key];
    if (g.files.empty()) {
      SeriesSummary& s = g.summary;
      s.uid = uid;
      s.number = std::atoi(trimmed(scanner.GetValue(name, kNumber)).c_str());
      s.description = trimmed(scanner.GetValue(name, kDescription));
      s.modality = trimmed(scanner.GetValue(name, kModality));
      s.rows = rows;
      s.cols = cols;
      const std::array<double, 3> r{iop[0], iop[1], iop[2]}, c{iop[3], iop[4], iop[5]};
      orientations[key] = {r, c};
      const std::array<double, 3> n{r[1] * c[2] - r[2] * c[1], r[2] * c[0] - r[0] * c[2], r[0] * c[1] - r[1] * c[0]};
      const int axis = static_cast<int>(std::max_element(n.begin(), n.end(), [](double x, double y) {
                                          return std::abs(x) < std::abs(y);
                                        }) - n.begin());
      // cos 37 degrees: a gantry tilt (up to ~30 degrees) keeps a slice axial.
      s.orientation = std::abs(n[axis]) < 0.8 ? "oblique" : axis == 2 ? "axial" : axis == 1 ? "coronal" : "sagittal";
      const std::vector<double> tilt = numbers(scanner.GetValue(name, kTilt), 1);
      s.tilt_deg = tilt.empty() ? 0.0 : std::abs(tilt[0]);
    }
    g.files.push_back(f);
    positions[key].push_back({ipp[0], ipp[1], ipp[2]});
  }
  if (!no_image.empty())
    warnings.push_back(fmt::format("skipped {} DICOM file{} without an image (no Rows, ImagePositionPatient or "
                                   "ImageOrientationPatient): {}{}",
                                   no_image.size(), no_image.size() == 1 ? "" : "s",
                                   fmt::join(no_image.begin(), no_image.begin() + std::min<std::size_t>(no_image.size(), 5), ", "),
                                   no_image.size() > 5 ? ", ..." : ""));
  std::vector<FoundSeries> out;
  for (auto& [key, g] : groups) {
    g.summary.files = static_cast<int>(g.files.size());
    if (g.files.size() > 1)
      g.summary.tilt_deg = stack_tilt_deg(positions[key], orientations[key].first, orientations[key].second);
    out.push_back(std::move(g));
  }
  std::stable_sort(out.begin(), out.end(), [](const FoundSeries& a, const FoundSeries& b) {
    return std::tie(a.summary.number, a.summary.uid, a.summary.files) < std::tie(b.summary.number, b.summary.uid, b.summary.files);
  });
  std::size_t best = 0;
  for (std::size_t s = 1; s < out.size(); ++s)
    if (better_default(out[s].summary, out[best].summary)) best = s;
  if (!out.empty()) out[best].summary.is_default = true;
  return out;
}

std::vector<FoundSeries> scan_dicom_folder(const fs::path& path, std::vector<std::string>& warnings) {
  const std::vector<std::string> files = gather_dicom_files(path, warnings);
  SCULPTOR_CHECK(!files.empty(), FormatError, "{}: no DICOM series found in the folder (and no .png/.tif slices)",
                 path.string());
  std::vector<FoundSeries> found = find_series(path, files, warnings);
  SCULPTOR_CHECK(!found.empty(), FormatError, "{}: no DICOM image series found ({} DICOM files, none an image)",
                 path.string(), files.size());
  return found;
}

// The series that ItkReadOptions::series names: a 0-based index into the listing, or a
// SeriesInstanceUID (several sub-series with one UID: the default pick among them).
std::size_t choose_series(const fs::path& path, const std::vector<FoundSeries>& found, const std::string& want) {
  std::string list;
  for (std::size_t s = 0; s < found.size(); ++s)
    list += fmt::format("{}{} {} ({} files)", s ? ", " : "", s, found[s].summary.uid, found[s].summary.files);
  if (want.empty()) {
    for (std::size_t s = 0; s < found.size(); ++s)
      if (found[s].summary.is_default) return s;
  }
  if (!want.empty() && std::all_of(want.begin(), want.end(), [](unsigned char c) { return std::isdigit(c); })) {
    const std::size_t index = std::stoul(want);
    SCULPTOR_CHECK(index < found.size(), InvalidArgument, "{}: series index {} out of range ({} series: {})",
                   path.string(), want, found.size(), list);
    return index;
  }
  std::size_t pick = found.size();
  for (std::size_t s = 0; s < found.size(); ++s)
    if (found[s].summary.uid == want && (pick == found.size() || better_default(found[s].summary, found[pick].summary)))
      pick = s;
  SCULPTOR_CHECK(pick < found.size(), InvalidArgument, "{}: no series '{}' (series: {})", path.string(), want, list);
  return pick;
}

RawVolume read_dicom_series(const fs::path& path, const ItkReadOptions& o) {
  RawVolume info;
  const std::vector<FoundSeries> found = scan_dicom_folder(path, info.warnings);
  const std::size_t chosen = choose_series(path, found, o.series);
  const std::vector<std::string>& files = found[chosen].files;
  for (const FoundSeries& f : found) info.series.push_back(f.summary);
  info.series_uid = found[chosen].summary.uid;
  info.series_description = found[chosen].summary.description;
  if (found.size() > 1)
    info.warnings.insert(info.warnings.begin(),
                         fmt::format("{} series in the folder; took {} ({}, {} slices{}); --series UID|N to choose",
                                     found.size(), chosen, info.series_uid, files.size(),
                                     info.series_description.empty() ? "" : ", '" + info.series_description + "'"));
  // Each slice on its own: its position, rescale and pixels (ITK's series reader would keep the
  // first slice's origin and one spacing, shearing a tilted stack).
  SliceStack stack;
  for (std::size_t f = 0; f < files.size(); ++f) {
    auto io = itk::GDCMImageIO::New();
    io->SetFileName(files[f]);
    auto reader = itk::ImageFileReader<FloatImage>::New();
    reader->SetImageIO(io);
    reader->SetFileName(files[f]);
    try {
      if (f == 0) {
        io->ReadImageInformation();
        check_header(path, *io, files.size(), o, false);
      }
      reader->Update();
    } catch (const itk::ExceptionObject& e) {
      throw FormatError(fmt::format("{}: {}", files[f], itk_message(e)));
    }
    FloatImage* img = reader->GetOutput();
    const auto size = img->GetLargestPossibleRegion().GetSize();
    if (f == 0) {
      info.rescale_slope = io->GetRescaleSlope();
      info.rescale_intercept = io->GetRescaleIntercept();
      info.pixel_type = itk::ImageIOBase::GetComponentTypeAsString(io->GetInternalComponentType());
      if (files.size() == 1 && size[2] > 1) {  // one multi-frame file: ITK's grid as it is
        RawVolume v = to_raw(files[f], img, o, 1.0, 0.0);
        v.format = "dicom";
        v.pixel_type = info.pixel_type;
        v.rescale_slope = info.rescale_slope;
        v.rescale_intercept = info.rescale_intercept;
        v.series_uid = info.series_uid;
        v.series_description = info.series_description;
        v.series = info.series;
        v.warnings = info.warnings;
        return v;
      }
      stack.cols = static_cast<int>(size[0]);
      stack.rows = static_cast<int>(size[1]);
      for (int a = 0; a < 3; ++a) {
        stack.row_dir[a] = img->GetDirection()[a][0];
        stack.col_dir[a] = img->GetDirection()[a][1];
      }
      stack.spacing_i_mm = img->GetSpacing()[0];
      stack.spacing_j_mm = img->GetSpacing()[1];
      stack.single_slice_mm = img->GetSpacing()[2];
      SCULPTOR_CHECK(std::isfinite(stack.spacing_i_mm) && stack.spacing_i_mm > 0 && std::isfinite(stack.spacing_j_mm) &&
                         stack.spacing_j_mm > 0,
                     FormatError, "{}: PixelSpacing {}\\{} (must be positive)", files[f], stack.spacing_j_mm,
                     stack.spacing_i_mm);
    }
    SCULPTOR_CHECK(size[2] == 1, FormatError, "{}: {} frames in a file of a {}-file series (expected one slice per file)",
                   files[f], size[2], files.size());
    SCULPTOR_CHECK(static_cast<int>(size[0]) == stack.cols && static_cast<int>(size[1]) == stack.rows, FormatError,
                   "{}: slice size {}x{} differs from the series' {}x{}", files[f], size[0], size[1], stack.cols,
                   stack.rows);
    double off = 0;
    for (int a = 0; a < 3; ++a)
      off = std::max({off, std::abs(img->GetDirection()[a][0] - stack.row_dir[a]),
                      std::abs(img->GetDirection()[a][1] - stack.col_dir[a])});
    SCULPTOR_CHECK(off < 1e-4, FormatError, "{}: ImageOrientationPatient differs from the series' first slice ({})",
                   files[f], files.front());
    SCULPTOR_CHECK(std::abs(img->GetSpacing()[0] - stack.spacing_i_mm) <= 1e-4 * stack.spacing_i_mm &&
                       std::abs(img->GetSpacing()[1] - stack.spacing_j_mm) <= 1e-4 * stack.spacing_j_mm,
                   FormatError, "{}: PixelSpacing {}\\{} differs from the series' {}\\{} ({})", files[f],
                   img->GetSpacing()[1], img->GetSpacing()[0], stack.spacing_j_mm, stack.spacing_i_mm, files.front());
    Slice s;
    s.file = files[f];
    for (int a = 0; a < 3; ++a) s.position_mm[a] = img->GetOrigin()[a];
    const float* src = img->GetBufferPointer();
    s.hu.assign(src, src + static_cast<std::size_t>(stack.cols) * stack.rows);
    const std::size_t bad = std::count_if(s.hu.begin(), s.hu.end(), [](float x) { return !std::isfinite(x); });
    SCULPTOR_CHECK(bad == 0, FormatError, "{}: {} pixels are NaN or infinite", files[f], bad);
    stack.slices.push_back(std::move(s));
  }
  RawVolume v;
  try {
    v = assemble_slice_stack(std::move(stack), SliceStackOptions{}, info.stack, info.warnings);
  } catch (const FormatError& e) {
    throw FormatError(fmt::format("{}: {}", path.string(), e.what()));
  }
  if (o.spacing_mm[0] > 0 && o.spacing_mm[1] > 0 && o.spacing_mm[2] > 0) v.spacing = o.spacing_mm;
  v.format = "dicom";
  v.files = static_cast<int>(files.size());
  v.pixel_type = info.pixel_type;
  v.rescale_slope = info.rescale_slope;
  v.rescale_intercept = info.rescale_intercept;
  v.series_uid = info.series_uid;
  v.series_description = info.series_description;
  v.series = std::move(info.series);
  v.stack = info.stack;
  v.warnings = std::move(info.warnings);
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
      v = read_dicom_series(path, o);
    }
  } else if (is_dicomdir(path)) {
    v = read_dicom_series(path, o);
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

std::vector<SeriesSummary> itk_list_dicom_series(const fs::path& path) {
  std::error_code ec;
  SCULPTOR_CHECK(fs::exists(path, ec), IoError, "{}: no such file or folder", path.string());
  SCULPTOR_CHECK(fs::is_directory(path, ec) || is_dicomdir(path), InvalidArgument,
                 "{}: not a folder or a DICOMDIR file", path.string());
  std::vector<std::string> warnings;
  std::vector<SeriesSummary> out;
  for (const FoundSeries& f : scan_dicom_folder(path, warnings)) out.push_back(f.summary);
  return out;
}

}  // namespace sculptor::volume::detail
