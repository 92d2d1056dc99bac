// Import of the official SCULPTOR release file (paradict.npy), DESIGN.md §2.
#include <algorithm>

#include "sculptor/core/error.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor {
namespace {

using io::NpyArray;
using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

const NpyArray& get_array(const io::PyValue& dict, const char* key, const std::string& ctx,
                          std::size_t ndim, std::int64_t dim0 = -1, std::int64_t last = -1) {
  const io::PyValue* v = dict.find(key);
  SCULPTOR_CHECK(v != nullptr, FormatError, "{}: official model has no key '{}'", ctx, key);
  SCULPTOR_CHECK(v->is_array(), FormatError, "{}: key '{}' is not a numpy array", ctx, key);
  const NpyArray& a = std::get<NpyArray>(v->value);
  SCULPTOR_CHECK(a.shape.size() == ndim, FormatError, "{}: key '{}' has {} dimensions, expected {}",
                 ctx, key, a.shape.size(), ndim);
  SCULPTOR_CHECK(dim0 < 0 || a.shape[0] == dim0, FormatError,
                 "{}: key '{}' has {} rows, expected {}", ctx, key, a.shape[0], dim0);
  SCULPTOR_CHECK(last < 0 || a.shape.back() == last, FormatError,
                 "{}: key '{}' has last dimension {}, expected {}", ctx, key, a.shape.back(), last);
  return a;
}

std::vector<float> floats(const NpyArray& a, const std::string& ctx, const char* key) {
  std::vector<float> v = a.to_vector<float>(fmt::format("{}: key '{}'", ctx, key));
  for (float x : v)
    SCULPTOR_CHECK(std::isfinite(x), FormatError, "{}: key '{}' contains NaN or Inf", ctx, key);
  return v;
}

// Writes official [N, Vpart, 3] directions into columns [col0, col0+N) of rows 3*v0.. of `out`.
void place_dirs(const NpyArray& a, int v0, int col0, BasisMatrix& out, const std::string& ctx,
                const char* key) {
  const std::vector<float> d = floats(a, ctx, key);
  const std::int64_t N = a.shape[0], Vp = a.shape[1];
  for (std::int64_t k = 0; k < N; ++k)
    for (std::int64_t v = 0; v < Vp; ++v)
      for (int c = 0; c < 3; ++c)
        out(3 * (v0 + v) + c, col0 + k) = d[static_cast<std::size_t>((k * Vp + v) * 3 + c)];
}

Eigen::MatrixX3i faces_of(const NpyArray& a, const std::string& ctx, const char* key) {
  const std::vector<std::int64_t> f =
      a.to_vector<std::int64_t>(fmt::format("{}: key '{}'", ctx, key));
  Eigen::MatrixX3i F(a.shape[0], 3);
  for (Eigen::Index i = 0; i < F.size(); ++i) {
    SCULPTOR_CHECK(f[i] >= 0 && f[i] < (std::int64_t{1} << 31), FormatError,
                   "{}: key '{}' has vertex index {}", ctx, key, f[i]);
    F(i / 3, i % 3) = static_cast<int>(f[i]);
  }
  return F;
}

}  // namespace

SculptorModel import_official(const io::PyValue& paradict, const std::string& ctx) {
  SCULPTOR_CHECK(paradict.is_dict(), FormatError,
                 "{}: expected a pickled dict (np.save of the official paradict)", ctx);
  const NpyArray& t_skull = get_array(paradict, "template_skull", ctx, 2, -1, 3);
  const NpyArray& t_face = get_array(paradict, "template_face", ctx, 2, -1, 3);
  const auto Vs = static_cast<int>(t_skull.shape[0]);
  const auto Vf = static_cast<int>(t_face.shape[0]);
  const int V = Vs + Vf;
  const NpyArray& skull_shape = get_array(paradict, "skull_shape", ctx, 3, -1, 3);
  const NpyArray& face_shape = get_array(paradict, "face_shape", ctx, 3, skull_shape.shape[0], 3);
  const NpyArray& skull_div = get_array(paradict, "skull_div", ctx, 3, -1, 3);
  const NpyArray& face_div = get_array(paradict, "face_div", ctx, 3, skull_div.shape[0], 3);
  SCULPTOR_CHECK(skull_shape.shape[1] == Vs && skull_div.shape[1] == Vs, FormatError,
                 "{}: 'skull_shape'/'skull_div' have {}/{} vertices, 'template_skull' has {}", ctx,
                 skull_shape.shape[1], skull_div.shape[1], Vs);
  SCULPTOR_CHECK(face_shape.shape[1] == Vf && face_div.shape[1] == Vf, FormatError,
                 "{}: 'face_shape'/'face_div' have {}/{} vertices, 'template_face' has {}", ctx,
                 face_shape.shape[1], face_div.shape[1], Vf);
  const NpyArray& pose_dir = get_array(paradict, "pose_dir", ctx, 2, kNumPoseFeatures, 3 * V);
  const NpyArray& weights = get_array(paradict, "lbs_weights", ctx, 2, V, kNumJoints);
  const NpyArray& j_reg = get_array(paradict, "J_reg", ctx, 2, kNumJoints, V);
  const NpyArray& parents = get_array(paradict, "parents", ctx, 1, kNumJoints);
  SCULPTOR_CHECK(parents.to_vector<std::int64_t>() == std::vector<std::int64_t>({-1, 0}),
                 FormatError, "{}: key 'parents' is not [-1, 0]", ctx);

  SculptorModel m;
  m.name = "sculptor-official";
  m.provenance = "imported from the official SCULPTOR release file " + ctx;
  m.posedirs_learned = true;
  const std::vector<float> ts = floats(t_skull, ctx, "template_skull");
  const std::vector<float> tf = floats(t_face, ctx, "template_face");
  m.v_template.resize(V, 3);
  std::copy(ts.begin(), ts.end(), m.v_template.data());
  std::copy(tf.begin(), tf.end(), m.v_template.data() + ts.size());

  // Official coefficient vector: [trait (skull_div/face_div), shape (skull_shape/face_shape)].
  const auto nt = static_cast<int>(skull_div.shape[0]);
  const auto ns = static_cast<int>(skull_shape.shape[0]);
  m.traitdirs.resize(3 * V, nt);
  m.shapedirs.resize(3 * V, ns);
  place_dirs(skull_div, 0, 0, m.traitdirs, ctx, "skull_div");
  place_dirs(face_div, Vs, 0, m.traitdirs, ctx, "face_div");
  place_dirs(skull_shape, 0, 0, m.shapedirs, ctx, "skull_shape");
  place_dirs(face_shape, Vs, 0, m.shapedirs, ctx, "face_shape");

  const std::vector<float> pd = floats(pose_dir, ctx, "pose_dir");  // [9, 3V]
  m.posedirs = Eigen::Map<const RowMatrixF>(pd.data(), kNumPoseFeatures, 3 * V).transpose();
  const std::vector<float> w = floats(weights, ctx, "lbs_weights");
  m.lbs_weights = Eigen::Map<const decltype(m.lbs_weights)>(w.data(), V, kNumJoints);
  const std::vector<float> jr = floats(j_reg, ctx, "J_reg");
  m.joint_regressor = Eigen::Map<const RowMatrixF>(jr.data(), kNumJoints, V).sparseView(0.0f, 0.0f);

  // Mandible = skull vertices that follow the jaw. They must be one contiguous run so that the
  // official vertex order can be kept with contiguous parts.
  std::vector<bool> is_mandible(Vs);
  int first = -1, last = -1, count = 0;
  for (int v = 0; v < Vs; ++v) {
    is_mandible[v] = m.lbs_weights(v, kJawJoint) > 0.5f;
    if (is_mandible[v]) {
      if (first < 0) first = v;
      last = v;
      ++count;
    }
  }
  SCULPTOR_CHECK(count > 0 && count < Vs, FormatError,
                 "{}: found {} of {} skull vertices with jaw weight > 0.5; cannot tell mandible "
                 "from maxilla",
                 ctx, count, Vs);
  SCULPTOR_CHECK(last - first + 1 == count && (first == 0 || last == Vs - 1), FormatError,
                 "{}: the mandible vertices (jaw weight > 0.5) are not one run at the start or end "
                 "of the skull (first {}, last {}, count {})",
                 ctx, first, last, count);
  const Eigen::MatrixX3i skull_faces =
      faces_of(get_array(paradict, "skullmesh_face", ctx, 2, -1, 3), ctx, "skullmesh_face");
  SCULPTOR_CHECK(
      skull_faces.size() == 0 || (skull_faces.minCoeff() >= 0 && skull_faces.maxCoeff() < Vs),
      FormatError, "{}: key 'skullmesh_face' indexes vertices outside 0..{}", ctx, Vs - 1);
  ModelPart mandible{"mandible", first, count, {}};
  ModelPart maxilla{"maxilla", first == 0 ? count : 0, Vs - count, {}};
  std::vector<Eigen::RowVector3i> fm, fx;
  for (Eigen::Index i = 0; i < skull_faces.rows(); ++i) {
    const Eigen::RowVector3i f = skull_faces.row(i);
    const int in_mandible = is_mandible[f(0)] + is_mandible[f(1)] + is_mandible[f(2)];
    SCULPTOR_CHECK(in_mandible == 0 || in_mandible == 3, FormatError,
                   "{}: skull triangle {} joins mandible and maxilla vertices", ctx, i);
    (in_mandible == 3 ? fm : fx).push_back(f);
  }
  auto to_local = [](const std::vector<Eigen::RowVector3i>& tris, int offset) {
    Eigen::MatrixX3i F(static_cast<Eigen::Index>(tris.size()), 3);
    for (std::size_t i = 0; i < tris.size(); ++i)
      F.row(static_cast<Eigen::Index>(i)) = tris[i].array() - offset;
    return F;
  };
  mandible.faces = to_local(fm, mandible.first_vertex);
  maxilla.faces = to_local(fx, maxilla.first_vertex);
  Eigen::MatrixX3i face_faces =
      faces_of(get_array(paradict, "facialmesh_face", ctx, 2, -1, 3), ctx, "facialmesh_face");
  // The face triangles may index the face alone or the whole vertex array.
  if (face_faces.size() > 0 && face_faces.minCoeff() >= Vs) face_faces.array() -= Vs;
  ModelPart face{"face", Vs, Vf, face_faces};
  if (first == 0) {
    m.parts = {mandible, maxilla, face};
  } else {
    m.parts = {maxilla, mandible, face};
  }
  validate_model(m, ctx);
  return m;
}

}  // namespace sculptor
