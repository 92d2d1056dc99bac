#pragma once
// numpy .npz archives (zip of .npy files; stored or deflated; zip64) via libzip.
#include <filesystem>
#include <map>
#include <string>
#include <string_view>

#include "sculptor/io/npy.hpp"

namespace sculptor::io {

// Key = member name without the ".npy" suffix, as numpy.load shows it.
using NpzArchive = std::map<std::string, NpyArray>;

// In-memory forms of read_npz/write_npz; `context` names the source in error messages.
NpzArchive parse_npz(std::string_view bytes, const std::string& context);
std::string serialize_npz(const NpzArchive& archive, bool compress = true);

NpzArchive read_npz(const std::filesystem::path& path);
// Writes atomically (temp file + rename). compress = deflate, as numpy.savez_compressed.
void write_npz(const std::filesystem::path& path, const NpzArchive& archive, bool compress = true);

}  // namespace sculptor::io
