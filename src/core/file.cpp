#include "sculptor/core/file.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <fstream>
#include <random>
#include <system_error>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace fs = std::filesystem;

void write_file_atomic(const fs::path& path, const std::function<void(std::ostream&)>& write) {
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::exists(dir, ec)) {
    throw IoError(fmt::format("{}: folder '{}' does not exist", path.string(), dir.string()));
  }
  std::random_device rd;
  const fs::path tmp =
      dir / fmt::format(".{}.tmp{:08x}", path.filename().string(), static_cast<unsigned>(rd()));
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw IoError(fmt::format("{}: cannot open for writing", tmp.string()));
      write(out);
      out.flush();
      if (!out) throw IoError(fmt::format("{}: write failed (disk full?)", path.string()));
    }
    fs::rename(tmp, path, ec);
    if (ec) {
      throw IoError(fmt::format("{}: cannot rename temporary file into place: {}", path.string(),
                                ec.message()));
    }
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
}

void write_bytes_atomic(const fs::path& path, std::string_view bytes) {
  write_file_atomic(path, [&](std::ostream& out) {
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  });
}

std::string read_file_bytes(const fs::path& path, std::uint64_t max_bytes) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw IoError(fmt::format("{}: no such file", path.string()));
  }
  const auto size = fs::file_size(path, ec);
  if (ec) throw IoError(fmt::format("{}: cannot read size: {}", path.string(), ec.message()));
  if (size > max_bytes) {
    throw IoError(fmt::format("{}: file is {} bytes, more than the limit of {} bytes",
                              path.string(), size, max_bytes));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(fmt::format("{}: cannot open for reading", path.string()));
  std::string bytes(size, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uint64_t>(in.gcount()) != size) {
    throw IoError(fmt::format("{}: short read ({} of {} bytes)", path.string(), in.gcount(), size));
  }
  return bytes;
}

std::string lower_extension(const fs::path& path) {
  std::string ext = path.extension().string();
  if (!ext.empty() && ext[0] == '.') ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

std::filesystem::path cache_dir() {
  if (const char* d = std::getenv("SCULPTOR_CACHE_DIR"); d && *d) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::filesystem::path(x) / "sculptor";
  if (const char* h = std::getenv("HOME"); h && *h) return std::filesystem::path(h) / ".cache" / "sculptor";
  return std::filesystem::temp_directory_path() / "sculptor";
}

}  // namespace sculptor
