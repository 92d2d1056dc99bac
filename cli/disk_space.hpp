#pragma once
// Requests that cannot fit on the disk are refused before they start writing.
#include <cstdint>
#include <filesystem>
#include <string>

namespace sculptor::cli {

// Bytes of the regular files under `dir` (0 when it does not exist).
std::uint64_t folder_bytes(const std::filesystem::path& dir);

// Throws InvalidArgument when `count` more outputs of about `bytes_each` (measured on one) need
// more than the free space of the file system holding `out` (or its nearest existing parent),
// less a margin of 2 % and 64 MB. The message gives both sizes and the count that would fit.
void check_output_fits(const std::string& command, const std::filesystem::path& out,
                       std::uint64_t bytes_each, std::int64_t count, const std::string& item);

// "1.5 GB", "640 MB", "12 kB"
std::string human_bytes(double bytes);

}  // namespace sculptor::cli
