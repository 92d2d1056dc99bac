#pragma once
// numpy .npz archives (zip of .npy files; stored or deflated; zip64) via libzip.
#include <filesystem>
#include <map>
#include <string>

#include "sculptor/io/npy.hpp"

namespace sculptor::io {

// Key = member name without the ".npy" suffix, as numpy.load shows it.
using NpzArchive = std::map<std::string, NpyArray>;

NpzArchive read_npz(const std::filesystem::path& path);
// Writes atomically (temp file + rename). compress = deflate, as numpy.savez_compressed.
void write_npz(const std::filesystem::path& path, const NpzArchive& archive, bool compress = true);

}  // namespace sculptor::io
