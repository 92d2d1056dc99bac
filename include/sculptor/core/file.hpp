#pragma once
// File helpers shared by every writer and reader: outputs are never half-written.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <ostream>
#include <string>
#include <string_view>

namespace sculptor {

// Writes through a temporary file in the same folder, then renames it over `path`.
// If `write` throws, the temporary is removed and `path` is left untouched.
void write_file_atomic(const std::filesystem::path& path,
                       const std::function<void(std::ostream&)>& write);
void write_bytes_atomic(const std::filesystem::path& path, std::string_view bytes);

// Reads a whole file; throws IoError naming the path when it cannot, and when it is larger
// than max_bytes (a guard against a huge file being read by mistake).
std::string read_file_bytes(const std::filesystem::path& path,
                            std::uint64_t max_bytes = std::uint64_t{16} << 30);

// Lower-case extension without the dot ("obj", "nii.gz" -> "gz").
std::string lower_extension(const std::filesystem::path& path);

// The folder for derived caches (the built-in model, the real templates): $SCULPTOR_CACHE_DIR,
// else $XDG_CACHE_HOME/sculptor, else ~/.cache/sculptor, else <tmp>/sculptor. Not created.
std::filesystem::path cache_dir();

// SHA-256 of a file's bytes, lower-case hex (OpenSSL), read in pieces (any size).
std::string sha256_of_file(const std::filesystem::path& path);

}  // namespace sculptor
