#include "sculptor/model/model_io.hpp"

#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/npz.hpp"

namespace sculptor {
namespace {

using io::NpyArray;
using io::NpzArchive;
using Shape = std::vector<std::int64_t>;

std::string shape_str(const Shape& s) {
  return fmt::format("[{}]", fmt::join(s, ","));
}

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

// Copies a numeric array (C order) into a matrix of rows x cols of any storage order.
template <class Matrix>
Matrix to_matrix(const NpyArray& a, Eigen::Index rows, Eigen::Index cols, const std::string& what) {
  using Scalar = typename Matrix::Scalar;
  using RowMajor = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Matrix m(rows, cols);
  if (a.dtype == io::dtype_of<Scalar>()) {
    if constexpr (Matrix::IsRowMajor) {
      std::memcpy(m.data(), a.as<Scalar>(what),
                  sizeof(Scalar) * static_cast<std::size_t>(m.size()));
    } else {
      m = Eigen::Map<const RowMajor>(a.as<Scalar>(what), rows, cols);
    }
  } else {
    const std::vector<Scalar> values = a.to_vector<Scalar>(what);
    m = Eigen::Map<const RowMajor>(values.data(), rows, cols);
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
  if (!m.shape_explained_variance.empty()) meta["shape_explained_variance"] = m.shape_explained_variance;
  if (!m.trait_explained_variance.empty()) meta["trait_explained_variance"] = m.trait_explained_variance;
  if (!m.appearance_explained_variance.empty())
    meta["appearance_explained_variance"] = m.appearance_explained_variance;
  if (!m.appearance_source.empty()) meta["appearance_source"] = m.appearance_source;
  if (!m.expression_names.empty()) meta["expression_names"] = m.expression_names;
  meta["joints"] = {"root", "jaw"};
  meta["parents"] = {-1, 0};
  meta["pose_feature"] = "(R_jaw - I) row-major, 9 values";
  nlohmann::json parts = nlohmann::json::array();
  for (const ModelPart& p : m.parts)
    parts.push_back({{"name", p.name},
                     {"first_vertex", p.first_vertex},
                     {"n_vertices", p.num_vertices},
                     {"n_faces", p.faces.rows()}});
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
  // Bases are [K, V, 3]: component-major, the bytes of the column-major BasisMatrix.
  npz["shapedirs"] = NpyArray::from<float>(m.shapedirs.data(), {m.shapedirs.cols(), V, 3});
  npz["traitdirs"] = NpyArray::from<float>(m.traitdirs.data(), {m.traitdirs.cols(), V, 3});
  npz["exprdirs"] =
      NpyArray::from<float>(m.exprdirs.data(), {m.exprdirs.cols(), m.exprdirs.rows() / 3, 3});
  BasisMatrix posedirs = m.posedirs;
  if (posedirs.size() == 0) posedirs.setZero(3 * V, kNumPoseFeatures);
  npz["posedirs"] = NpyArray::from<float>(posedirs.data(), {kNumPoseFeatures, V, 3});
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

void check_info_shape(const io::NpyInfo& info, const Shape& expected, const std::string& ctx,
                      const std::string& key, const std::string& why = "") {
  NpyArray probe;
  probe.shape = info.shape;
  check_shape(probe, expected, ctx, key, why);
}

// Reads a member into a matrix; float32/int32 little-endian C-order members (everything we
// write) go straight from the file into the matrix, so a load holds each array once.
template <class Matrix>
Matrix read_matrix(const io::NpzReader& reader, const std::string& key, const Shape& expected,
                   const std::string& ctx, const std::string& why = "") {
  if (!reader.contains(key)) throw FormatError(fmt::format("{}: key '{}' is missing", ctx, key));
  const io::NpyInfo info = reader.info(key);
  check_info_shape(info, expected, ctx, key, why);
  const Eigen::Index rows = info.shape.empty() ? 1 : info.shape[0];
  Eigen::Index cols = 1;
  for (std::size_t i = 1; i < info.shape.size(); ++i) cols *= info.shape[i];
  using Scalar = typename Matrix::Scalar;
  const std::string what = fmt::format("{}: key '{}'", ctx, key);
  if constexpr (Matrix::IsRowMajor || Matrix::ColsAtCompileTime == 1) {
    if (info.dtype == io::dtype_of<Scalar>() && !info.big_endian && !info.fortran_order) {
      Matrix m(rows, cols);
      reader.read_data(key, m.data(), sizeof(Scalar) * static_cast<std::size_t>(m.size()));
      if constexpr (std::is_floating_point_v<Scalar>) {
        SCULPTOR_CHECK(m.allFinite(), FormatError, "{}: contains NaN or Inf", what);
      }
      return m;
    }
  }
  return to_matrix<Matrix>(reader.read(key), rows, cols, what);
}

SculptorModel model_from_npz(const io::NpzReader& npz, const std::string& ctx) {
  if (!npz.contains("meta")) throw FormatError(fmt::format("{}: key 'meta' is missing", ctx));
  const std::vector<std::uint8_t> raw =
      npz.read("meta").to_vector<std::uint8_t>(ctx + ": key 'meta'");
  nlohmann::json meta = nlohmann::json::parse(raw.begin(), raw.end(), nullptr, false);
  SCULPTOR_CHECK(!meta.is_discarded() && meta.is_object(), FormatError,
                 "{}: key 'meta' is not a JSON object", ctx);
  SCULPTOR_CHECK(meta.value("format", "") == "sculptor-model", FormatError,
                 "{}: meta.format is '{}', expected 'sculptor-model'", ctx,
                 meta.value("format", ""));
  const std::string version = meta.value("format_version", "");
  int major = -1, minor = -1;
  SCULPTOR_CHECK(std::sscanf(version.c_str(), "%d.%d", &major, &minor) == 2, FormatError,
                 "{}: meta.format_version is '{}', expected 'MAJOR.MINOR'", ctx, version);
  SCULPTOR_CHECK(
      major <= kModelFormatMajor, FormatError,
      "{}: model format version {} is newer than this build reads ({}.x); update sculptor", ctx,
      version, kModelFormatMajor);

  SculptorModel m;
  m.name = meta.value("name", "sculptor");
  m.provenance = meta.value("provenance", "");
  m.posedirs_learned = meta.value("posedirs_learned", false);
  auto explained = [&](const char* key, int count) {
    std::vector<double> v;
    if (meta.contains(key)) {
      const nlohmann::json& a = meta[key];
      SCULPTOR_CHECK(a.is_array() && std::all_of(a.begin(), a.end(),
                                                 [](const nlohmann::json& x) { return x.is_number(); }),
                     FormatError, "{}: meta '{}' is not an array of numbers", ctx, key);
      v = a.get<std::vector<double>>();
    }
    SCULPTOR_CHECK(v.empty() || static_cast<int>(v.size()) == count, FormatError,
                   "{}: meta '{}' has {} values, expected {} (one per component)", ctx, key,
                   v.size(), count);
    for (double x : v)
      SCULPTOR_CHECK(std::isfinite(x) && x >= 0 && x <= 1 + 1e-9, FormatError,
                     "{}: meta '{}' holds {}, expected fractions in [0, 1]", ctx, key, x);
    return v;
  };
  m.shape_explained_variance = explained("shape_explained_variance", meta.value("n_shape", 0));
  m.trait_explained_variance = explained("trait_explained_variance", meta.value("n_trait", 0));
  m.appearance_explained_variance =
      explained("appearance_explained_variance", meta.value("n_appearance", 0));
  SCULPTOR_CHECK(!meta.contains("appearance_source") || meta["appearance_source"].is_string(),
                 FormatError, "{}: meta.appearance_source is not a string", ctx);
  m.appearance_source = meta.value("appearance_source", "");
  if (meta.contains("expression_names")) {
    const nlohmann::json& names = meta["expression_names"];
    SCULPTOR_CHECK(names.is_array() && std::all_of(names.begin(), names.end(),
                                                   [](const nlohmann::json& x) { return x.is_string(); }),
                   FormatError, "{}: meta.expression_names is not an array of strings", ctx);
    m.expression_names = names.get<std::vector<std::string>>();
  }

  m.v_template = read_matrix<VerticesF>(npz, "v_template", {-1, 3}, ctx);
  const std::int64_t V = m.v_template.rows();

  const nlohmann::json parts = meta.value("parts", nlohmann::json::array());
  SCULPTOR_CHECK(parts.is_array(), FormatError, "{}: meta.parts is not a list", ctx);
  const RowMatrixI ranges =
      read_matrix<RowMatrixI>(npz, "part_ranges", {static_cast<std::int64_t>(parts.size()), 2}, ctx,
                              " (one row per entry of meta.parts)");
  for (std::size_t i = 0; i < parts.size(); ++i) {
    ModelPart p;
    p.name = parts[i].is_object() ? parts[i].value("name", "") : "";
    SCULPTOR_CHECK(!p.name.empty(), FormatError, "{}: meta.parts[{}] has no name", ctx, i);
    p.first_vertex = ranges(static_cast<Eigen::Index>(i), 0);
    p.num_vertices = ranges(static_cast<Eigen::Index>(i), 1);
    p.faces = read_matrix<RowMatrixI>(npz, "faces_" + p.name, {-1, 3}, ctx);
    m.parts.push_back(std::move(p));
  }

  // [K, V, 3] members are read straight into the column-major [3V, K] matrix.
  auto basis = [&](const std::string& key, std::int64_t rows_v, std::int64_t cols) {
    if (!npz.contains(key)) throw FormatError(fmt::format("{}: key '{}' is missing", ctx, key));
    const io::NpyInfo info = npz.info(key);
    check_info_shape(info, {cols, rows_v, 3}, ctx, key);
    BasisMatrix b(3 * rows_v, info.shape[0]);
    if (info.dtype == io::DType::Float32 && !info.big_endian && !info.fortran_order) {
      npz.read_data(key, b.data(), sizeof(float) * static_cast<std::size_t>(b.size()));
    } else {
      const std::vector<float> values =
          npz.read(key).to_vector<float>(fmt::format("{}: key '{}'", ctx, key));
      std::copy(values.begin(), values.end(), b.data());
    }
    SCULPTOR_CHECK(b.allFinite(), FormatError, "{}: key '{}' contains NaN or Inf", ctx, key);
    return b;
  };
  m.shapedirs = basis("shapedirs", V, meta.value("n_shape", -1));
  m.traitdirs = basis("traitdirs", V, meta.value("n_trait", -1));
  const int face = m.find_part("face");
  const std::int64_t n_expr = meta.value("n_expression", 0);
  if (npz.contains("exprdirs") && face >= 0 && n_expr > 0) {
    const std::int64_t Vf = m.parts[face].num_vertices;
    m.exprdirs = basis("exprdirs", Vf, n_expr);
  }
  m.posedirs = basis("posedirs", V, kNumPoseFeatures);

  m.lbs_weights = read_matrix<decltype(m.lbs_weights)>(npz, "lbs_weights", {V, kNumJoints}, ctx);
  m.joint_regressor =
      sparse_from_dense(read_matrix<RowMatrixF>(npz, "joint_regressor", {kNumJoints, V}, ctx));
  if (npz.contains("parents")) {
    const std::vector<std::int64_t> parents =
        npz.read("parents").to_vector<std::int64_t>(ctx + ": key 'parents'");
    SCULPTOR_CHECK(parents == std::vector<std::int64_t>({-1, 0}), FormatError,
                   "{}: key 'parents' is not [-1, 0] (root, jaw)", ctx);
  }

  const nlohmann::json lm = meta.value("landmarks", nlohmann::json::object());
  SCULPTOR_CHECK(lm.is_object(), FormatError, "{}: meta.landmarks is not an object", ctx);
  for (auto it = lm.begin(); it != lm.end(); ++it) {
    LandmarkGroup g;
    g.name = it.key();
    SCULPTOR_CHECK(it.value().is_array(), FormatError,
                   "{}: meta.landmarks.{} is not a list of names", ctx, g.name);
    for (const auto& n : it.value()) {
      SCULPTOR_CHECK(n.is_string(), FormatError, "{}: meta.landmarks.{} has a non-string name", ctx,
                     g.name);
      g.names.push_back(n.get<std::string>());
    }
    const auto n = static_cast<std::int64_t>(g.names.size());
    g.vertices = read_matrix<RowMatrixI>(npz, "landmarks_" + g.name + "_vertices", {n, 3}, ctx,
                                         " (one row per name in meta.landmarks)");
    g.weights = read_matrix<RowMatrixF>(npz, "landmarks_" + g.name + "_weights", {n, 3}, ctx);
    m.landmarks.push_back(std::move(g));
  }

  if (npz.contains("uv")) m.uv = read_matrix<RowMatrixF>(npz, "uv", {-1, 2}, ctx);
  if (npz.contains("tex_mean")) {
    const io::NpyInfo info = npz.info("tex_mean");
    check_info_shape(info, {-1, -1, 3}, ctx, "tex_mean");
    m.tex_height = static_cast<int>(info.shape[0]);
    m.tex_width = static_cast<int>(info.shape[1]);
    RowMatrixF mean = read_matrix<RowMatrixF>(npz, "tex_mean", {-1, -1, 3}, ctx);
    mean.resize(1, mean.size());
    m.tex_mean = mean;
    if (npz.contains("tex_basis")) {
      const RowMatrixF basis_t =
          read_matrix<RowMatrixF>(npz, "tex_basis", {-1, m.tex_height, m.tex_width, 3}, ctx);
      m.tex_basis = basis_t.transpose();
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
  const io::NpzReader npz(path);
  return model_from_npz(npz, path.string());
}

}  // namespace sculptor
