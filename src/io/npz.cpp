#include "sculptor/io/npz.hpp"

#include <zip.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>
#include <vector>

#include "io/npy_detail.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace {

constexpr std::string_view kSuffix = ".npy";
// Deflate cannot expand data more than ~1032:1; a member claiming more is corrupt or a bomb.
constexpr std::uint64_t kMaxDeflateRatio = 1100;
// zlib's default level, as numpy.savez_compressed; libzip's own default (9) is ~10x slower
// for a few percent smaller files.
constexpr zip_uint32_t kDeflateLevel = 6;
// Fixed member timestamp (2000-01-01 12:00 UTC) so the same arrays give the same bytes.
constexpr std::time_t kMemberMtime = 946728000;

struct ZipDiscard {
  void operator()(zip_t* archive) const { zip_discard(archive); }
};
struct ZipFileClose {
  void operator()(zip_file_t* file) const { zip_fclose(file); }
};
struct ZipSourceFree {
  void operator()(zip_source_t* source) const { zip_source_free(source); }
};
using ZipPtr = std::unique_ptr<zip_t, ZipDiscard>;
using ZipFilePtr = std::unique_ptr<zip_file_t, ZipFileClose>;
using ZipSourcePtr = std::unique_ptr<zip_source_t, ZipSourceFree>;

// zip_error_t owns a message buffer; this frees it on every path.
struct ZipError {
  zip_error_t error;
  ZipError() { zip_error_init(&error); }
  ~ZipError() { zip_error_fini(&error); }
  ZipError(const ZipError&) = delete;
  ZipError& operator=(const ZipError&) = delete;
  std::string message() { return zip_error_strerror(&error); }
};

std::string read_member(zip_t* archive, zip_uint64_t index, const zip_stat_t& stat,
                        std::uint64_t archive_size, const std::string& member) {
  if ((stat.valid & ZIP_STAT_ENCRYPTION_METHOD) && stat.encryption_method != ZIP_EM_NONE) {
    throw FormatError(fmt::format("{}: is encrypted, expected a plain member", member));
  }
  if (!(stat.valid & ZIP_STAT_SIZE) || !(stat.valid & ZIP_STAT_COMP_SIZE)) {
    throw FormatError(fmt::format("{}: the zip directory gives no size", member));
  }
  if (stat.comp_size > archive_size) {
    throw FormatError(
        fmt::format("{}: compressed size is {} bytes, larger than the {}-byte archive", member,
                    stat.comp_size, archive_size));
  }
  const bool stored = (stat.valid & ZIP_STAT_COMP_METHOD) && stat.comp_method == ZIP_CM_STORE;
  const std::uint64_t max_size = stored ? stat.comp_size : stat.comp_size * kMaxDeflateRatio + 1024;
  if (stat.size > max_size) {
    throw FormatError(fmt::format(
        "{}: uncompressed size is {} bytes, expected at most {} for {} compressed bytes", member,
        stat.size, max_size, stat.comp_size));
  }
  ZipFilePtr file(zip_fopen_index(archive, index, 0));
  if (!file) {
    throw FormatError(fmt::format("{}: cannot open: {}", member, zip_strerror(archive)));
  }
  std::string data(stat.size, '\0');
  std::uint64_t got = 0;
  while (got < data.size()) {
    const zip_int64_t n = zip_fread(file.get(), data.data() + got, data.size() - got);
    if (n < 0) {
      throw FormatError(fmt::format("{}: cannot read: {}", member, zip_file_strerror(file.get())));
    }
    if (n == 0) break;
    got += static_cast<std::uint64_t>(n);
  }
  // One more read reaches the end of the stream, where libzip checks the CRC.
  char extra = 0;
  const zip_int64_t tail = got == data.size() ? zip_fread(file.get(), &extra, 1) : 0;
  if (tail < 0) {
    throw FormatError(fmt::format("{}: cannot read: {}", member, zip_file_strerror(file.get())));
  }
  if (got != data.size() || tail != 0) {
    throw FormatError(fmt::format("{}: holds {} bytes, the zip directory says {}", member,
                                  got + static_cast<std::uint64_t>(tail), stat.size));
  }
  return data;
}

std::string source_bytes(zip_source_t* source) {
  if (zip_source_open(source) < 0) {
    throw IoError(fmt::format("write_npz: cannot reopen the in-memory archive: {}",
                              zip_error_strerror(zip_source_error(source))));
  }
  std::string bytes;
  const bool ok = zip_source_seek(source, 0, SEEK_END) == 0 && [&] {
    const zip_int64_t size = zip_source_tell(source);
    if (size < 0 || zip_source_seek(source, 0, SEEK_SET) != 0) return false;
    bytes.resize(static_cast<std::size_t>(size));
    return zip_source_read(source, bytes.data(), bytes.size()) == size;
  }();
  zip_source_close(source);
  if (!ok) {
    throw IoError(fmt::format("write_npz: cannot read back the in-memory archive: {}",
                              zip_error_strerror(zip_source_error(source))));
  }
  return bytes;
}

}  // namespace

NpzArchive parse_npz(std::string_view bytes, const std::string& context) {
  // libzip treats zero bytes as a new empty archive; a file on disk that is empty is not one.
  if (bytes.empty()) {
    throw FormatError(
        fmt::format("{}: file is empty, expected a zip archive of .npy members", context));
  }
  ZipError error;
  ZipSourcePtr source(zip_source_buffer_create(bytes.data(), bytes.size(), 0, &error.error));
  if (!source) {
    throw FormatError(fmt::format("{}: cannot read as zip: {}", context, error.message()));
  }
  ZipPtr archive(zip_open_from_source(source.get(), ZIP_RDONLY | ZIP_CHECKCONS, &error.error));
  if (!archive) {
    throw FormatError(fmt::format("{}: not a readable zip archive: {}", context, error.message()));
  }
  source.release();  // now owned by the archive

  NpzArchive result;
  const zip_int64_t count = zip_get_num_entries(archive.get(), 0);
  for (zip_int64_t i = 0; i < count; ++i) {
    const auto index = static_cast<zip_uint64_t>(i);
    zip_stat_t stat;
    zip_stat_init(&stat);
    if (zip_stat_index(archive.get(), index, 0, &stat) != 0 || !(stat.valid & ZIP_STAT_NAME)) {
      throw FormatError(
          fmt::format("{}: cannot read zip entry {}: {}", context, i, zip_strerror(archive.get())));
    }
    const std::string name = stat.name;
    const std::string member = fmt::format("{}: member '{}'", context, name);
    if (name.size() < kSuffix.size() || !name.ends_with(kSuffix)) {
      throw FormatError(
          fmt::format("{}: is not a .npy file, expected only '<key>.npy' members", member));
    }
    const std::string key = name.substr(0, name.size() - kSuffix.size());
    if (result.contains(key)) {
      throw FormatError(fmt::format("{}: appears twice in the archive", member));
    }
    const std::string data = read_member(archive.get(), index, stat, bytes.size(), member);
    result.emplace(key, parse_npy(data, member));
  }
  return result;
}

std::string serialize_npz(const NpzArchive& archive, bool compress) {
  // Serialise every member first so that a bad array throws before any zip work.
  std::vector<std::string> members;
  members.reserve(archive.size());
  for (const auto& [key, array] : archive) {
    if (key.empty() || key.find('\0') != std::string::npos) {
      throw InvalidArgument(
          fmt::format("write_npz: key '{}' is empty or contains NUL, expected a name", key));
    }
    try {
      members.push_back(serialize_npy(array));
    } catch (const Error& e) {
      throw InvalidArgument(fmt::format("write_npz: key '{}': {}", key, e.what()));
    }
  }
  // libzip writes nothing for an archive without members; numpy writes the bare end record.
  if (archive.empty()) return std::string("PK\x05\x06", 4) + std::string(18, '\0');

  ZipError error;
  ZipSourcePtr buffer(zip_source_buffer_create(nullptr, 0, 0, &error.error));
  if (!buffer) throw IoError(fmt::format("write_npz: cannot create a buffer: {}", error.message()));
  ZipPtr zip(zip_open_from_source(buffer.get(), ZIP_TRUNCATE, &error.error));
  if (!zip) throw IoError(fmt::format("write_npz: cannot start an archive: {}", error.message()));
  zip_source_keep(buffer.get());  // the archive holds one reference, `buffer` the other

  std::size_t i = 0;
  for (const auto& entry : archive) {
    const std::string& bytes = members[i++];
    const std::string name = entry.first + std::string(kSuffix);
    zip_source_t* member = zip_source_buffer(zip.get(), bytes.data(), bytes.size(), 0);
    if (!member) {
      throw IoError(fmt::format("write_npz: member '{}': {}", name, zip_strerror(zip.get())));
    }
    const zip_int64_t index = zip_file_add(zip.get(), name.c_str(), member, ZIP_FL_ENC_UTF_8);
    if (index < 0) {
      zip_source_free(member);
      throw IoError(fmt::format("write_npz: member '{}': {}", name, zip_strerror(zip.get())));
    }
    const auto idx = static_cast<zip_uint64_t>(index);
    const zip_int32_t method = compress ? ZIP_CM_DEFLATE : ZIP_CM_STORE;
    if (zip_set_file_compression(zip.get(), idx, method, compress ? kDeflateLevel : 0) != 0 ||
        zip_file_set_mtime(zip.get(), idx, kMemberMtime, 0) != 0) {
      throw IoError(fmt::format("write_npz: member '{}': {}", name, zip_strerror(zip.get())));
    }
  }
  if (zip_close(zip.get()) != 0) {
    throw IoError(fmt::format("write_npz: cannot finish the archive: {}", zip_strerror(zip.get())));
  }
  zip.release();  // zip_close freed it
  return source_bytes(buffer.get());
}

NpzArchive read_npz(const std::filesystem::path& path) {
  return parse_npz(read_file_bytes(path), path.string());
}

void write_npz(const std::filesystem::path& path, const NpzArchive& archive, bool compress) {
  const std::string bytes = serialize_npz(archive, compress);
  write_bytes_atomic(path, bytes);
}

}  // namespace sculptor::io

// ---- NpzReader: member-by-member reads from the file ----------------------------------------

namespace sculptor::io {

struct NpzReader::Impl {
  std::string path;
  ZipPtr archive;
  std::uint64_t archive_size = 0;
  std::vector<std::string> keys;
  std::map<std::string, zip_uint64_t> index;

  std::string member(const std::string& key) const {
    return fmt::format("{}: member '{}.npy'", path, key);
  }
  zip_uint64_t find(const std::string& key) const {
    const auto it = index.find(key);
    if (it == index.end()) throw FormatError(fmt::format("{}: key '{}' is missing", path, key));
    return it->second;
  }
  // Opens the member and reads its .npy preamble; the file is left at the first data byte.
  ZipFilePtr open(const std::string& key, NpyInfo& info) const {
    const zip_uint64_t i = find(key);
    const std::string where = member(key);
    ZipFilePtr file(zip_fopen_index(archive.get(), i, 0));
    if (!file)
      throw FormatError(fmt::format("{}: cannot open: {}", where, zip_strerror(archive.get())));
    auto read_exact = [&](char* dst, std::size_t n) {
      std::size_t got = 0;
      while (got < n) {
        const zip_int64_t r = zip_fread(file.get(), dst + got, n - got);
        if (r < 0)
          throw FormatError(
              fmt::format("{}: cannot read: {}", where, zip_file_strerror(file.get())));
        if (r == 0) throw FormatError(fmt::format("{}: ends inside the .npy header", where));
        got += static_cast<std::size_t>(r);
      }
    };
    char pre[12];
    read_exact(pre, 8);
    if (std::string_view(pre, 6) != "\x93NUMPY") {
      throw FormatError(fmt::format("{}: does not start with the .npy magic", where));
    }
    const int major = static_cast<unsigned char>(pre[6]);
    std::uint32_t header_len = 0;
    if (major == 1) {
      read_exact(pre + 8, 2);
      header_len = static_cast<unsigned char>(pre[8]) | (static_cast<unsigned char>(pre[9]) << 8);
    } else if (major == 2 || major == 3) {
      read_exact(pre + 8, 4);
      for (int b = 3; b >= 0; --b)
        header_len = (header_len << 8) | static_cast<unsigned char>(pre[8 + b]);
    } else {
      throw FormatError(fmt::format("{}: .npy version {} is not 1, 2 or 3", where, major));
    }
    zip_stat_t stat;
    zip_stat_init(&stat);
    zip_stat_index(archive.get(), i, 0, &stat);
    if (header_len > stat.size) {
      throw FormatError(fmt::format("{}: header length {} exceeds the member size {}", where,
                                    header_len, stat.size));
    }
    std::string text(header_len, '\0');
    read_exact(text.data(), header_len);
    const detail::NpyHeader h = detail::parse_npy_header(text, where);
    info.dtype = h.dtype;
    info.shape = h.shape;
    info.big_endian = h.big_endian;
    info.fortran_order = h.fortran_order;
    const auto bytes = detail::byte_count(h.shape, dtype_size(h.dtype));
    const std::uint64_t preamble = (major == 1 ? 10 : 12) + std::uint64_t{header_len};
    if (!bytes || h.dtype == DType::Object || *bytes + preamble != stat.size) {
      throw FormatError(fmt::format("{}: shape {} of {} needs {} data bytes, the member has {}",
                                    where, detail::format_shape(h.shape), dtype_name(h.dtype),
                                    bytes ? *bytes : 0, stat.size - std::min(stat.size, preamble)));
    }
    info.data_bytes = *bytes;
    return file;
  }
};

NpzReader::NpzReader(const std::filesystem::path& path) : impl_(std::make_unique<Impl>()) {
  impl_->path = path.string();
  std::error_code ec;
  impl_->archive_size = std::filesystem::file_size(path, ec);
  if (ec) throw IoError(fmt::format("{}: no such file", impl_->path));
  if (impl_->archive_size == 0) {
    throw FormatError(
        fmt::format("{}: file is empty, expected a zip archive of .npy members", impl_->path));
  }
  int err = 0;
  impl_->archive.reset(zip_open(impl_->path.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &err));
  if (!impl_->archive) {
    ZipError error;
    zip_error_set(&error.error, err, errno);
    throw FormatError(
        fmt::format("{}: not a readable zip archive: {}", impl_->path, error.message()));
  }
  const zip_int64_t count = zip_get_num_entries(impl_->archive.get(), 0);
  for (zip_int64_t i = 0; i < count; ++i) {
    const char* name = zip_get_name(impl_->archive.get(), static_cast<zip_uint64_t>(i), 0);
    const std::string n = name ? name : "";
    if (!n.ends_with(kSuffix)) {
      throw FormatError(fmt::format("{}: member '{}' is not a .npy file", impl_->path, n));
    }
    const std::string key = n.substr(0, n.size() - kSuffix.size());
    if (!impl_->index.emplace(key, static_cast<zip_uint64_t>(i)).second) {
      throw FormatError(fmt::format("{}: member '{}' appears twice", impl_->path, n));
    }
    impl_->keys.push_back(key);
  }
}

NpzReader::~NpzReader() = default;

const std::vector<std::string>& NpzReader::keys() const {
  return impl_->keys;
}

bool NpzReader::contains(const std::string& key) const {
  return impl_->index.count(key) > 0;
}

NpyInfo NpzReader::info(const std::string& key) const {
  NpyInfo info;
  impl_->open(key, info);
  return info;
}

NpyArray NpzReader::read(const std::string& key) const {
  const zip_uint64_t i = impl_->find(key);
  zip_stat_t stat;
  zip_stat_init(&stat);
  if (zip_stat_index(impl_->archive.get(), i, 0, &stat) != 0) {
    throw FormatError(
        fmt::format("{}: cannot stat: {}", impl_->member(key), zip_strerror(impl_->archive.get())));
  }
  const std::string data =
      read_member(impl_->archive.get(), i, stat, impl_->archive_size, impl_->member(key));
  return parse_npy(data, impl_->member(key));
}

void NpzReader::read_data(const std::string& key, void* dst, std::size_t bytes) const {
  NpyInfo info;
  ZipFilePtr file = impl_->open(key, info);
  const std::string where = impl_->member(key);
  if (info.big_endian || info.fortran_order) {
    throw FormatError(
        fmt::format("{}: is big-endian or Fortran-ordered; read() converts it", where));
  }
  if (bytes != info.data_bytes) {
    throw FormatError(fmt::format("{}: holds {} data bytes, the caller expected {}", where,
                                  info.data_bytes, bytes));
  }
  auto* out = static_cast<char*>(dst);
  std::size_t got = 0;
  while (got < bytes) {
    const zip_int64_t n = zip_fread(file.get(), out + got, bytes - got);
    if (n < 0)
      throw FormatError(fmt::format("{}: cannot read: {}", where, zip_file_strerror(file.get())));
    if (n == 0)
      throw FormatError(fmt::format("{}: ends after {} of {} data bytes", where, got, bytes));
    got += static_cast<std::size_t>(n);
  }
  char extra;
  if (zip_fread(file.get(), &extra, 1) != 0) {  // reaching the end makes libzip check the CRC
    throw FormatError(fmt::format("{}: CRC mismatch or trailing bytes after the data", where));
  }
}

}  // namespace sculptor::io
