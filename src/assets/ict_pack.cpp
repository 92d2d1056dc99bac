#include "ict_pack.hpp"

#include <fmt/format.h>

#include <charconv>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/npz.hpp"

namespace sculptor::assets {
namespace fs = std::filesystem;
namespace {

// The "v x y z" lines of an OBJ, in order (faces, normals and UVs are not needed).
std::vector<float> obj_positions(const fs::path& path) {
  const std::string text = read_file_bytes(path);
  SCULPTOR_CHECK(text.rfind("version https://git-lfs", 0) != 0, FormatError,
                 "{}: a Git LFS pointer, not the mesh (download the file itself)", path.string());
  std::vector<float> v;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t end = text.find('\n', at);
    if (end == std::string::npos) end = text.size();
    if (end - at > 2 && text[at] == 'v' && text[at + 1] == ' ') {
      const char* p = text.data() + at + 2;
      const char* e = text.data() + end;
      for (int c = 0; c < 3; ++c) {
        while (p < e && (*p == ' ' || *p == '\t')) ++p;
        float x = 0;
        const auto r = std::from_chars(p, e, x);
        SCULPTOR_CHECK(r.ec == std::errc(), FormatError, "{}: vertex {}: cannot read coordinate {}",
                       path.string(), v.size() / 3, c);
        v.push_back(x);
        p = r.ptr;
      }
    }
    at = end + 1;
  }
  SCULPTOR_CHECK(!v.empty(), FormatError, "{}: no vertices", path.string());
  return v;
}

io::NpyArray stack(const std::vector<fs::path>& files, std::size_t values) {
  std::vector<float> all;
  all.reserve(files.size() * values);
  for (const fs::path& f : files) {
    const std::vector<float> v = obj_positions(f);
    SCULPTOR_CHECK(v.size() == values, FormatError, "{}: {} vertices, the neutral mesh has {}",
                   f.string(), v.size() / 3, values / 3);
    all.insert(all.end(), v.begin(), v.end());
  }
  const auto V = static_cast<std::int64_t>(values / 3);
  return io::NpyArray::from<float>(all.data(), {static_cast<std::int64_t>(files.size()), V, 3});
}

}  // namespace

void pack_ict_facekit_shapes(const fs::path& dir, const fs::path& out) {
  const std::vector<float> neutral = obj_positions(dir / "generic_neutral_mesh.obj");
  const fs::path json_path = dir / "vertex_indices.json";
  std::vector<std::string> expressions;
  try {
    expressions = nlohmann::json::parse(read_file_bytes(json_path))
                      .at("expressions")
                      .get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: 'expressions': {}", json_path.string(), e.what()));
  }
  std::vector<fs::path> identity, expression;
  for (int i = 0; i < 100; ++i)
    identity.push_back(dir / "FaceXModel" / fmt::format("identity{:03d}.obj", i));
  for (const std::string& e : expressions) expression.push_back(dir / "FaceXModel" / (e + ".obj"));
  io::NpzArchive npz;
  npz["neutral"] =
      io::NpyArray::from<float>(neutral.data(), {static_cast<std::int64_t>(neutral.size() / 3), 3});
  npz["identity"] = stack(identity, neutral.size());
  npz["expression"] = stack(expression, neutral.size());
  io::write_npz(out, npz);
}

}  // namespace sculptor::assets
