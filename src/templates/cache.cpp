// The real templates' cache file (one .npz), checked against the SHA-256 of their sources.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <nlohmann/json.hpp>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/npz.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace sculptor::templates {
namespace {

// Bump when what build_real_templates makes changes, so that old caches are rebuilt.
constexpr int kTemplatesVersion = 2;  // 2: the mandible's rami grafted (condyles)

using io::NpyArray;
using io::NpzArchive;
using Shape = std::vector<std::int64_t>;

template <class T, class M>
NpyArray rows(const M& m) {
  const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m.template cast<T>();
  return NpyArray::from<T>(r.data(), {static_cast<std::int64_t>(r.rows()), static_cast<std::int64_t>(r.cols())});
}

NpyArray bytes_of(const std::string& s) {
  return NpyArray::from<std::uint8_t>(reinterpret_cast<const std::uint8_t*>(s.data()),
                                      {static_cast<std::int64_t>(s.size())});
}

NpyArray stack(const std::vector<Eigen::MatrixX3d>& modes, Eigen::Index vertices) {
  std::vector<float> v(modes.size() * static_cast<size_t>(vertices) * 3);
  size_t k = 0;
  for (const auto& m : modes)
    for (Eigen::Index i = 0; i < vertices; ++i)
      for (int c = 0; c < 3; ++c) v[k++] = static_cast<float>(m(i, c));
  return NpyArray::from<float>(v.data(), {static_cast<std::int64_t>(modes.size()), vertices, 3});
}

nlohmann::json landmarks_json(const std::vector<anatomy::VertexLandmark>& ls) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& l : ls) j.push_back({{"name", l.name}, {"part", anatomy::to_string(l.part)}, {"vertex", l.vertex}});
  return j;
}

struct Reader {
  const NpzArchive& npz;
  std::string file;
  const NpyArray& get(const std::string& key) const {
    const auto it = npz.find(key);
    SCULPTOR_CHECK(it != npz.end(), FormatError, "{}: no array '{}'", file, key);
    return it->second;
  }
  template <class T, int C>
  Eigen::Matrix<T, Eigen::Dynamic, C> matrix(const std::string& key) const {
    const NpyArray& a = get(key);
    SCULPTOR_CHECK(a.shape.size() == 2 && a.shape[1] == C, FormatError, "{}: '{}' has {} dimensions, expected [n, {}]",
                   file, key, a.shape.size(), C);
    const std::vector<T> v = a.to_vector<T>(file + ": " + key);
    Eigen::Matrix<T, Eigen::Dynamic, C> m(a.shape[0], C);
    for (std::int64_t i = 0; i < a.shape[0]; ++i)
      for (int c = 0; c < C; ++c) m(i, c) = v[static_cast<size_t>(i * C + c)];
    return m;
  }
  std::string text(const std::string& key) const {
    const NpyArray& a = get(key);
    const std::vector<std::uint8_t> v = a.to_vector<std::uint8_t>(file + ": " + key);
    return {v.begin(), v.end()};
  }
  std::vector<Eigen::MatrixX3d> modes(const std::string& key, Eigen::Index vertices) const {
    const NpyArray& a = get(key);
    SCULPTOR_CHECK(a.shape.size() == 3 && a.shape[1] == vertices && a.shape[2] == 3, FormatError,
                   "{}: '{}' is not [K, {}, 3]", file, key, vertices);
    const std::vector<double> v = a.to_vector<double>(file + ": " + key);
    std::vector<Eigen::MatrixX3d> out(static_cast<size_t>(a.shape[0]), Eigen::MatrixX3d(vertices, 3));
    size_t k = 0;
    for (auto& m : out)
      for (Eigen::Index i = 0; i < vertices; ++i)
        for (int c = 0; c < 3; ++c) m(i, c) = v[k++];
    return out;
  }
};

std::vector<anatomy::VertexLandmark> landmarks_from(const nlohmann::json& j, const std::string& what,
                                                    const std::string& file, Eigen::Index vertices) {
  std::vector<anatomy::VertexLandmark> out;
  for (const auto& e : j) {
    anatomy::VertexLandmark l;
    l.name = e.at("name").get<std::string>();
    const std::string part = e.at("part").get<std::string>();
    l.part = part == "mandible" ? anatomy::Part::Mandible
                                : (part == "maxilla" ? anatomy::Part::Maxilla : anatomy::Part::Face);
    l.vertex = e.at("vertex").get<int>();
    SCULPTOR_CHECK(l.vertex >= 0 && l.vertex < vertices, FormatError, "{}: {} landmark '{}' has vertex {} of {}", file,
                   what, l.name, l.vertex, vertices);
    out.push_back(std::move(l));
  }
  return out;
}

Eigen::VectorXi ids_from(const Reader& r, const std::string& key) {
  const Eigen::Matrix<int, Eigen::Dynamic, 1> m = r.matrix<int, 1>(key);
  return m;
}

}  // namespace

void save_real_templates(const std::filesystem::path& path, const anatomy::RealTemplates& t) {
  NpzArchive npz;
  const auto& f = t.face;
  npz["face_V"] = rows<double>(f.mesh.V);
  npz["face_F"] = rows<std::int32_t>(f.mesh.F);
  npz["face_UV"] = rows<double>(f.mesh.UV);
  npz["face_F_uv"] = rows<std::int32_t>(f.mesh.F_uv);
  npz["face_ibug68"] = rows<std::int32_t>(Eigen::MatrixXi(f.ibug68));
  npz["face_identity"] = stack(f.identity, f.mesh.V.rows());
  npz["face_expressions"] = stack(f.expressions, f.mesh.V.rows());
  for (const auto* b : {&t.mandible, &t.maxilla}) {
    const std::string p = b == &t.mandible ? "mandible" : "maxilla";
    npz[p + "_V"] = rows<double>(b->mesh.V);
    npz[p + "_F"] = rows<std::int32_t>(b->mesh.F);
  }
  npz["condyle_left"] = rows<std::int32_t>(Eigen::MatrixXi(t.mandible.condyle_left));
  npz["condyle_right"] = rows<std::int32_t>(Eigen::MatrixXi(t.mandible.condyle_right));
  nlohmann::json meta = {{"version", kTemplatesVersion},
                         {"skin_vertices", f.skin_vertices},
                         {"facial", landmarks_json(f.facial)},
                         {"mandible", landmarks_json(t.mandible.skeletal)},
                         {"maxilla", landmarks_json(t.maxilla.skeletal)},
                         {"expression_names", f.expression_names},
                         {"sources", nlohmann::json::array()}};
  for (const auto& s : t.sources) meta["sources"].push_back({{"path", s.path}, {"sha256", s.sha256}, {"licence", s.licence}});
  npz["meta"] = bytes_of(meta.dump(1));
  io::write_npz(path, npz);
}

anatomy::RealTemplates load_real_templates(const std::filesystem::path& path) {
  const NpzArchive npz = io::read_npz(path);
  const Reader r{npz, path.string()};
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(r.text("meta"));
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: meta: {}", path.string(), e.what()));
  }
  anatomy::RealTemplates t;
  try {
    SCULPTOR_CHECK(meta.at("version").get<int>() == kTemplatesVersion, FormatError,
                   "{}: templates version {}, this build makes version {}", path.string(),
                   meta.at("version").get<int>(), kTemplatesVersion);
    auto& f = t.face;
    f.mesh.V = r.matrix<double, 3>("face_V");
    f.mesh.F = r.matrix<int, 3>("face_F");
    f.mesh.UV = r.matrix<double, 2>("face_UV");
    f.mesh.F_uv = r.matrix<int, 3>("face_F_uv");
    f.ibug68 = ids_from(r, "face_ibug68");
    f.identity = r.modes("face_identity", f.mesh.V.rows());
    f.expressions = r.modes("face_expressions", f.mesh.V.rows());
    f.skin_vertices = meta.at("skin_vertices").get<int>();
    f.facial = landmarks_from(meta.at("facial"), "facial", path.string(), f.mesh.V.rows());
    f.expression_names = meta.at("expression_names").get<std::vector<std::string>>();
    for (auto* b : {&t.mandible, &t.maxilla}) {
      const std::string p = b == &t.mandible ? "mandible" : "maxilla";
      b->mesh.V = r.matrix<double, 3>(p + "_V");
      b->mesh.F = r.matrix<int, 3>(p + "_F");
      b->skeletal = landmarks_from(meta.at(p), p, path.string(), b->mesh.V.rows());
    }
    t.mandible.condyle_left = ids_from(r, "condyle_left");
    t.mandible.condyle_right = ids_from(r, "condyle_right");
    for (const auto& s : meta.at("sources"))
      t.sources.push_back({s.at("path").get<std::string>(), s.at("sha256").get<std::string>(),
                           s.at("licence").get<std::string>()});
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: meta: {}", path.string(), e.what()));
  }
  auto check_faces = [&](const TriMesh& m, const char* what) {
    SCULPTOR_CHECK(m.F.size() == 0 || (m.F.minCoeff() >= 0 && m.F.maxCoeff() < m.V.rows()), FormatError,
                   "{}: {} faces index outside its {} vertices", path.string(), what, m.V.rows());
  };
  check_faces(t.face.mesh, "face");
  check_faces(t.mandible.mesh, "mandible");
  check_faces(t.maxilla.mesh, "maxilla");
  SCULPTOR_CHECK(t.face.mesh.F_uv.rows() == t.face.mesh.F.rows(), FormatError, "{}: face_F_uv has {} rows, face_F {}",
                 path.string(), t.face.mesh.F_uv.rows(), t.face.mesh.F.rows());
  return t;
}

int real_templates_version() { return kTemplatesVersion; }

std::filesystem::path real_templates_cache_path() {
  return cache_dir() / fmt::format("real_templates_v{}.npz", kTemplatesVersion);
}

std::shared_ptr<const anatomy::RealTemplates> load_or_build_real_templates(const std::filesystem::path& data_root,
                                                                          const RealTemplateOptions& options) {
  const std::filesystem::path cache = real_templates_cache_path();
  if (std::filesystem::exists(cache)) {
    try {
      anatomy::RealTemplates t = load_real_templates(cache);
      bool same = !t.sources.empty();
      for (const auto& s : t.sources) same = same && sha256_of_file(data_root / s.path) == s.sha256;
      if (same) return std::make_shared<const anatomy::RealTemplates>(std::move(t));
      spdlog::info("real templates: the cached {} came from other source files; rebuilding", cache.string());
    } catch (const Error& e) {
      spdlog::warn("real templates: cannot use the cache ({}); rebuilding", e.what());
    }
  }
  spdlog::info("real templates: building from {} into {} (seconds)", data_root.string(), cache.string());
  auto t = std::make_shared<const anatomy::RealTemplates>(build_real_templates(data_root, options));
  std::error_code ec;
  std::filesystem::create_directories(cache.parent_path(), ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create the cache folder: {}", cache.parent_path().string(), ec.message());
  save_real_templates(cache, *t);
  return t;
}

}  // namespace sculptor::templates
