#include <cstdlib>

#include "sculptor/assets/assets.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/io/mesh_io.hpp"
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
  if (usable(shared)) return shared;
  // `sculptor assets fetch ict-facekit` and `... artisynth` lay the cache out as the data root is.
  const fs::path fetched = assets::assets_dir();
  return usable(fetched) ? fetched : fs::path{};
}

TriMesh read_dynjaw_mesh(const std::filesystem::path& path) {
  SCULPTOR_CHECK(std::filesystem::is_regular_file(path), IoError,
                 "{} is missing (the dynjaw folder must hold jaw.obj and maxilla.obj)", path.string());
  const TriMesh in = io::read_obj(path);
  SCULPTOR_CHECK(in.num_faces() > 0, FormatError, "{}: no triangles", path.string());
  TriMesh m;
  m.V.resize(in.V.rows(), 3);
  m.V.col(0) = in.V.col(0);
  m.V.col(1) = in.V.col(2);
  m.V.col(2) = -in.V.col(1);
  m.F = in.F;
  return m;
}

}  // namespace sculptor::templates
