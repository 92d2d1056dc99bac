#pragma once
// numpy .npz archives (zip of .npy files; stored or deflated; zip64) via libzip.
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "sculptor/io/npy.hpp"

namespace sculptor::io {

// Key = member name without the ".npy" suffix, as numpy.load shows it.
using NpzArchive = std::map<std::string, NpyArray>;

// In-memory forms of read_npz/write_npz; `context` names the source in error messages.
NpzArchive parse_npz(std::string_view bytes, const std::string& context);
std::string serialize_npz(const NpzArchive& archive, bool compress = true);

NpzArchive read_npz(const std::filesystem::path& path);

// Header of one .npy member: what its data holds, before reading it.
struct NpyInfo {
  DType dtype = DType::Float64;
  std::vector<std::int64_t> shape;
  bool big_endian = false;
  bool fortran_order = false;
  std::uint64_t data_bytes = 0;
};

// Reads an archive member by member straight from the file (libzip reads the path on demand),
// so that loading needs no more memory than the arrays the caller keeps. read_npz instead
// holds the whole file and every array at once.
class NpzReader {
 public:
  explicit NpzReader(const std::filesystem::path& path);
  ~NpzReader();
  NpzReader(const NpzReader&) = delete;
  NpzReader& operator=(const NpzReader&) = delete;

  const std::vector<std::string>& keys() const;
  bool contains(const std::string& key) const;
  NpyInfo info(const std::string& key) const;  // throws FormatError if absent or malformed
  NpyArray read(const std::string& key) const;
  // Copies the member's element bytes, exactly info(key).data_bytes of them, into `dst`
  // without an intermediate buffer. Only for little-endian, C-order members (else use read()).
  void read_data(const std::string& key, void* dst, std::size_t bytes) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};
// Writes atomically (temp file + rename). compress = deflate, as numpy.savez_compressed.
void write_npz(const std::filesystem::path& path, const NpzArchive& archive, bool compress = true);

}  // namespace sculptor::io
