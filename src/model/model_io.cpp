#include "sculptor/model/model_io.hpp"

#include <algorithm>
#include <cstring>

#include <fmt/ranges.h>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/npz.hpp"

namespace sculptor {
namespace {

using io::NpyArray;
using io::NpzArchive;
using Shape = std::vector<std::int64_t>;

std::string shape_str(const Shape& s) { return fmt::format("[{}]", fmt::join(s, ",")); }

// Expected shape with -1 as "any size".
void check_shape(const NpyArray& a, const Shape& expected, const std::string& context,
                 const std::string& key, const std::string& why = "") {
  bool ok = a.shape.size() == expected.size();
  for (std::size_t i = 0; ok && i < expected.size(); ++i)
    ok = expected[i] < 0 || expected[i] == a.shape[i];
  if (!ok) {
    Shape shown = expected;
    throw FormatError(fmt::format("{}: key '{}' has shape {}, expected {}{}", context, key,
                                  shape_str(a.shape), shape_str(shown), why));
  }
}

const NpyArray& require(const NpzArchive& npz, const std::string& key, const std::string& context) {
  const auto it = npz.find(key);
  if (it == npz.end()) throw FormatError(fmt::format("{}: key '{}' is missing", context, key));
  return it->second;
}

// Copies a numeric array into a row-major float matrix of rows x cols (C order).
template <class Matrix>
Matrix to_matrix(const NpyArray& a, Eigen::Index rows, Eigen::Index cols, const std::string& what) {
  using Scalar = typename Matrix::Scalar;
  Matrix m(rows, cols);
  if (a.dtype == io::dtype_of<Scalar>()) {
    std::memcpy(m.data(), a.as<Scalar>(what), sizeof(Scalar) * static_cast<std::size_t>(m.size()));
  } else {
    const std::vector<Scalar> values = a.to_vector<Scalar>(what);
    std::copy(values.begin(), values.end(), m.data());
  }
  if constexpr (std::is_floating_point_v<Scalar>) {
    SCULPTOR_CHECK(m.allFinite(), FormatError, "{}: contains NaN or Inf", what);
  }
  return m;
}

template <class Matrix>
NpyArray to_npy(const Matrix& m, Shape shape) {
  using Scalar = typename Matrix::Scalar;
  const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm = m;
  return NpyArray::from<Scalar>(rm.data(), std::move(shape));
}

using RowMatrixI = Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

Eigen::SparseMatrix<float, Eigen::RowMajor> sparse_from_dense(const RowMatrixF& dense) {
  return dense.sparseView(0.0f, 0.0f);
}

}  // namespace

nlohmann::json model_meta(const SculptorModel& m) {
  nlohmann::json meta;
  meta["format"] = "sculptor-model";
  meta["format_version"] = fmt::format("{}.{}", kModelFormatMajor, kModelFormatMinor);
  meta["name"] = m.name;
  meta["units"] = "mm";
  meta["axes"] = "right-handed; +X subject's left, +Y up, +Z out of the face";
  meta["provenance"] = m.provenance;
  meta["n_vertices"] = m.num_vertices();
  meta["n_shape"] = m.num_shape();
  meta["n_trait"] = m.num_trait();
  meta["n_expression"] = m.num_expression();
  meta["n_appearance"] = m.num_appearance();
  meta["posedirs_learned"] = m.posedirs_learned;
  meta["joints"] = {"root", "jaw"};
  meta["parents"] = {-1, 0};
  meta["pose_feature"] = "(R_jaw - I) row-major, 9 values";
  nlohmann::json parts = nlohmann::json::array();
  for (const ModelPart& p : m.parts)
    parts.push_back({{"name", p.name}, {"first_vertex", p.first_vertex},
                     {"n_vertices", p.num_vertices}, {"n_faces", p.faces.rows()}});
  meta["parts"] = parts;
  nlohmann::json lm = nlohmann::json::object();
  for (const LandmarkGroup& g : m.landmarks) lm[g.name] = g.names;
  meta["landmarks"] = lm;
  if (m.tex_width > 0) meta["texture"] = {{"width", m.tex_width}, {"height", m.tex_height}};
  return meta;
}

void save_model(const std::filesystem::path& path, const SculptorModel& m) {
  validate_model(m, path.string());
  const std::int64_t V = m.num_vertices();
  NpzArchive npz;
  const std::string meta = model_meta(m).dump(2);
  npz["meta"] = NpyArray::from<std::uint8_t>(reinterpret_cast<const std::uint8_t*>(meta.data()),
                                             {static_cast<std::int64_t>(meta.size())});
  npz["v_template"] = NpyArray::from<float>(m.v_template.data(), {V, 3});
  RowMatrixI ranges(static_cast<Eigen::Index>(m.parts.size()), 2);
  for (std::size_t i = 0; i < m.parts.size(); ++i) {
    ranges(static_cast<Eigen::Index>(i), 0) = m.parts[i].first_vertex;
    ranges(static_cast<Eigen::Index>(i), 1) = m.parts[i].num_vertices;
    npz["faces_" + m.parts[i].name] = to_npy(m.parts[i].faces, {m.parts[i].faces.rows(), 3});
  }
  npz["part_ranges"] = to_npy(ranges, {ranges.rows(), 2});
  npz["shapedirs"] = NpyArray::from<float>(m.shapedirs.data(), {V, 3, m.shapedirs.cols()});
  npz["traitdirs"] = NpyArray::from<float>(m.traitdirs.data(), {V, 3, m.traitdirs.cols()});
  npz["exprdirs"] = NpyArray::from<float>(m.exprdirs.data(), {m.exprdirs.rows() / 3, 3, m.exprdirs.cols()});
  BasisMatrix posedirs = m.posedirs;
  if (posedirs.size() == 0) posedirs.setZero(3 * V, kNumPoseFeatures);
  npz["posedirs"] = NpyArray::from<float>(posedirs.data(), {V, 3, kNumPoseFeatures});
  npz["lbs_weights"] = NpyArray::from<float>(m.lbs_weights.data(), {V, kNumJoints});
  const RowMatrixF J = RowMatrixF(m.joint_regressor);
  npz["joint_regressor"] = NpyArray::from<float>(J.data(), {kNumJoints, V});
  const std::int32_t parents[2] = {-1, 0};
  npz["parents"] = NpyArray::from<std::int32_t>(parents, {2});
  for (const LandmarkGroup& g : m.landmarks) {
    npz["landmarks_" + g.name + "_vertices"] = to_npy(g.vertices, {g.vertices.rows(), 3});
    npz["landmarks_" + g.name + "_weights"] = to_npy(g.weights, {g.weights.rows(), 3});
  }
  if (m.uv.size() > 0) npz["uv"] = to_npy(m.uv, {m.uv.rows(), 2});
  if (m.tex_mean.size() > 0) {
    npz["tex_mean"] = to_npy(m.tex_mean, {m.tex_height, m.tex_width, 3});
    const RowMatrixF basis_t = m.tex_basis.transpose();  // [A, H*W*3]
    npz["tex_basis"] = to_npy(basis_t, {basis_t.rows(), m.tex_height, m.tex_width, 3});
  }
  io::write_npz(path, npz, /*compress=*/false);
}

namespace {

SculptorModel model_from_npz(NpzArchive& npz, const std::string& ctx) {
  const NpyArray& meta_bytes = require(npz, "meta", ctx);
  const std::vector<std::uint8_t> raw = meta_bytes.to_vector<std::uint8_t>(ctx + ": key 'meta'");
  nlohmann::json meta = nlohmann::json::parse(raw.begin(), raw.end(), nullptr, false);
  SCULPTOR_CHECK(!meta.is_discarded() && meta.is_object(), FormatError,
                 "{}: key 'meta' is not a JSON object", ctx);
  SCULPTOR_CHECK(meta.value("format", "") == "sculptor-model", FormatError,
                 "{}: meta.format is '{}', expected 'sculptor-model'", ctx, meta.value("format", ""));
  const std::string version = meta.value("format_version", "");
  int major = -1, minor = -1;
  SCULPTOR_CHECK(std::sscanf(version.c_str(), "%d.%d", &major, &minor) == 2, FormatError,
                 "{}: meta.format_version is '{}', expected 'MAJOR.MINOR'", ctx, version);
  SCULPTOR_CHECK(major <= kModelFormatMajor, FormatError,
                 "{}: model format version {} is newer than this build reads ({}.x); update sculptor",
                 ctx, version, kModelFormatMajor);

  SculptorModel m;
  m.name = meta.value("name", "sculptor");
  m.provenance = meta.value("provenance", "");
  m.posedirs_learned = meta.value("posedirs_learned", false);
  auto key_ctx = [&](const std::string& key) { return fmt::format("{}: key '{}'", ctx, key); };
  // Each array is dropped from the archive once converted, to keep peak memory near 1x.
  auto take = [&](const std::string& key) {
    auto node = npz.extract(key);
    if (node.empty()) throw FormatError(fmt::format("{}: key '{}' is missing", ctx, key));
    return std::move(node.mapped());
  };

  NpyArray a = take("v_template");
  check_shape(a, {-1, 3}, ctx, "v_template");
  const std::int64_t V = a.shape[0];
  m.v_template = to_matrix<VerticesF>(a, V, 3, key_ctx("v_template"));

  const nlohmann::json parts = meta.value("parts", nlohmann::json::array());
  a = take("part_ranges");
  check_shape(a, {static_cast<std::int64_t>(parts.size()), 2}, ctx, "part_ranges",
              " (one row per entry of meta.parts)");
  const RowMatrixI ranges = to_matrix<RowMatrixI>(a, a.shape[0], 2, key_ctx("part_ranges"));
  for (std::size_t i = 0; i < parts.size(); ++i) {
    ModelPart p;
    p.name = parts[i].value("name", "");
    SCULPTOR_CHECK(!p.name.empty(), FormatError, "{}: meta.parts[{}] has no name", ctx, i);
    p.first_vertex = ranges(static_cast<Eigen::Index>(i), 0);
    p.num_vertices = ranges(static_cast<Eigen::Index>(i), 1);
    const std::string fk = "faces_" + p.name;
    a = take(fk);
    check_shape(a, {-1, 3}, ctx, fk);
    p.faces = to_matrix<Eigen::MatrixX3i>(a, a.shape[0], 3, key_ctx(fk));
    m.parts.push_back(std::move(p));
  }

  auto basis = [&](const std::string& key, std::int64_t rows_v, std::int64_t cols) {
    NpyArray b = take(key);
    check_shape(b, {rows_v, 3, cols}, ctx, key);
    return to_matrix<BasisMatrix>(b, 3 * rows_v, b.shape[2], key_ctx(key));
  };
  m.shapedirs = basis("shapedirs", V, meta.value("n_shape", -1));
  m.traitdirs = basis("traitdirs", V, meta.value("n_trait", -1));
  const int face = m.find_part("face");
  const std::int64_t n_expr = meta.value("n_expression", 0);
  if (npz.count("exprdirs") && face >= 0) {
    m.exprdirs = basis("exprdirs", m.parts[face].num_vertices, n_expr);
    if (n_expr == 0) m.exprdirs.resize(0, 0);
  }
  m.posedirs = basis("posedirs", V, kNumPoseFeatures);

  a = take("lbs_weights");
  check_shape(a, {V, kNumJoints}, ctx, "lbs_weights");
  m.lbs_weights = to_matrix<decltype(m.lbs_weights)>(a, V, kNumJoints, key_ctx("lbs_weights"));
  a = take("joint_regressor");
  check_shape(a, {kNumJoints, V}, ctx, "joint_regressor");
  m.joint_regressor = sparse_from_dense(to_matrix<RowMatrixF>(a, kNumJoints, V, key_ctx("joint_regressor")));
  if (npz.count("parents")) {
    const std::vector<std::int64_t> parents = take("parents").to_vector<std::int64_t>(key_ctx("parents"));
    SCULPTOR_CHECK(parents == std::vector<std::int64_t>({-1, 0}), FormatError,
                   "{}: key 'parents' is not [-1, 0] (root, jaw)", ctx);
  }

  const nlohmann::json lm = meta.value("landmarks", nlohmann::json::object());
  for (auto it = lm.begin(); it != lm.end(); ++it) {
    LandmarkGroup g;
    g.name = it.key();
    g.names = it.value().get<std::vector<std::string>>();
    const auto n = static_cast<std::int64_t>(g.names.size());
    const std::string vk = "landmarks_" + g.name + "_vertices", wk = "landmarks_" + g.name + "_weights";
    a = take(vk);
    check_shape(a, {n, 3}, ctx, vk, " (one row per name in meta.landmarks)");
    g.vertices = to_matrix<Eigen::MatrixX3i>(a, n, 3, key_ctx(vk));
    a = take(wk);
    check_shape(a, {n, 3}, ctx, wk);
    g.weights = to_matrix<Eigen::MatrixX3f>(a, n, 3, key_ctx(wk));
    m.landmarks.push_back(std::move(g));
  }

  if (npz.count("uv")) {
    a = take("uv");
    check_shape(a, {-1, 2}, ctx, "uv");
    m.uv = to_matrix<Eigen::MatrixX2f>(a, a.shape[0], 2, key_ctx("uv"));
  }
  if (npz.count("tex_mean")) {
    a = take("tex_mean");
    check_shape(a, {-1, -1, 3}, ctx, "tex_mean");
    m.tex_height = static_cast<int>(a.shape[0]);
    m.tex_width = static_cast<int>(a.shape[1]);
    m.tex_mean = to_matrix<RowMatrixF>(a, 1, a.size(), key_ctx("tex_mean"));
    if (npz.count("tex_basis")) {
      a = take("tex_basis");
      check_shape(a, {-1, m.tex_height, m.tex_width, 3}, ctx, "tex_basis");
      m.tex_basis = to_matrix<RowMatrixF>(a, a.shape[0], a.size() / std::max<std::int64_t>(1, a.shape[0]),
                                          key_ctx("tex_basis"))
                        .transpose();
    }
  }
  validate_model(m, ctx);
  return m;
}

}  // namespace

SculptorModel load_model(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == "npy" || ext == "pkl") {
    return import_official(io::read_pickled_npy(path), path.string());
  }
  SCULPTOR_CHECK(ext == "npz", InvalidArgument,
                 "{}: unknown model file type '.{}', expected .npz (sculptor) or .npy (official)",
                 path.string(), ext);
  NpzArchive npz = io::read_npz(path);
  return model_from_npz(npz, path.string());
}

}  // namespace sculptor
