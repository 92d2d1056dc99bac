#include <cstdlib>

#include "sculptor/templates/real_templates.hpp"

namespace sculptor::templates {

std::filesystem::path find_data_root() {
  namespace fs = std::filesystem;
  auto usable = [](const fs::path& p) {
    std::error_code ec;
    return fs::is_directory(p / "ict-facekit", ec) && fs::is_directory(p / "skull" / "artisynth" / "dynjaw", ec);
  };
  if (const char* env = std::getenv("SCULPTOR_DATA_DIR"); env != nullptr && *env != '\0') {
    const fs::path p(env);
    return usable(p) ? p : fs::path{};
  }
  const fs::path shared = fs::path("..") / "shared" / "data";
  return usable(shared) ? shared : fs::path{};
}

}  // namespace sculptor::templates
