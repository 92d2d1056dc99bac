#include "disk_space.hpp"

#include <fmt/format.h>

#include <system_error>

#include "sculptor/core/error.hpp"

namespace sculptor::cli {
namespace fs = std::filesystem;

std::uint64_t folder_bytes(const fs::path& dir) {
  std::uint64_t n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    std::error_code e2;
    if (it->is_regular_file(e2)) n += it->file_size(e2);
  }
  return n;
}

std::string human_bytes(double b) {
  if (b >= 1e12) return fmt::format("{:.1f} TB", b / 1e12);
  if (b >= 1e9) return fmt::format("{:.1f} GB", b / 1e9);
  if (b >= 1e6) return fmt::format("{:.0f} MB", b / 1e6);
  return fmt::format("{:.0f} kB", b / 1e3);
}

void check_output_fits(const std::string& command, const fs::path& out, std::uint64_t bytes_each,
                       std::int64_t count, const std::string& item) {
  if (count <= 0 || bytes_each == 0) return;
  fs::path probe = fs::absolute(out);
  std::error_code ec;
  while (!fs::exists(probe, ec) && probe.has_parent_path() && probe != probe.parent_path())
    probe = probe.parent_path();
  const fs::space_info space = fs::space(probe, ec);
  if (ec) return;  // unknown file system: nothing to say
  const double need = static_cast<double>(bytes_each) * static_cast<double>(count);
  const double usable = static_cast<double>(space.available) * 0.98 - 64e6;
  if (need <= usable) return;
  const double fit = usable > 0 ? usable / static_cast<double>(bytes_each) : 0.0;
  throw InvalidArgument(fmt::format(
      "{}: {} more {}s of about {} each need {}, but {} has {} free; at most about {} would fit "
      "(free space, "
      "a smaller count, or another -o)",
      command, count, item, human_bytes(static_cast<double>(bytes_each)), human_bytes(need),
      probe.string(), human_bytes(static_cast<double>(space.available)),
      static_cast<std::int64_t>(fit)));
}

}  // namespace sculptor::cli
