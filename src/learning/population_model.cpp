#include "sculptor/learning/population_model.hpp"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cstdlib>

#include "sculptor/anatomy/surgery.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor::learning {
namespace {

constexpr int kBuilderVersion = 1;

Eigen::VectorXd flatten(const anatomy::Subject& s) {
  const Eigen::Index nm = s.mandible.V.rows(), nx = s.maxilla.V.rows(), nf = s.face.V.rows();
  Eigen::VectorXd x(3 * (nm + nx + nf));
  Eigen::Index o = 0;
  for (const TriMesh* m : {&s.mandible, &s.maxilla, &s.face})
    for (Eigen::Index v = 0; v < m->V.rows(); ++v, o += 3)
      x.segment<3>(o) = m->V.row(v).transpose();
  return x;
}

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Squared distance from p to the nearest of every `stride`-th row of V.
double nearest_sq(const Eigen::MatrixX3d& V, const Eigen::RowVector3d& p, int stride) {
  double best = 1e300;
  for (Eigen::Index i = 0; i < V.rows(); i += stride)
    best = std::min(best, (V.row(i) - p).squaredNorm());
  return best;
}

LandmarkGroup vertex_group(const std::string& name, const std::vector<std::string>& names,
                           const std::vector<int>& vertices) {
  LandmarkGroup g;
  g.name = name;
  g.names = names;
  g.vertices.resize(static_cast<Eigen::Index>(vertices.size()), 3);
  g.weights.resize(static_cast<Eigen::Index>(vertices.size()), 3);
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    g.vertices.row(static_cast<Eigen::Index>(i)).setConstant(vertices[i]);
    g.weights.row(static_cast<Eigen::Index>(i)) << 1, 0, 0;
  }
  return g;
}

}  // namespace

Pca pca(const Eigen::MatrixXd& X, int k, bool centred) {
  const Eigen::Index N = X.rows();
  SCULPTOR_CHECK(N >= 2 && k >= 1 && k <= (centred ? N - 1 : N), InvalidArgument,
                 "pca: {} samples cannot give {} {} components", N, k,
                 centred ? "centred" : "uncentred");
  Pca out;
  out.mean =
      centred ? Eigen::VectorXd(X.colwise().mean().transpose()) : Eigen::VectorXd::Zero(X.cols());
  const Eigen::MatrixXd Y = X.rowwise() - out.mean.transpose();
  // Gram matrix trick: N x N eigenproblem instead of D x D (D = 3V is ~10^5).
  const Eigen::MatrixXd G = Y * Y.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G);
  SCULPTOR_CHECK(eig.info() == Eigen::Success, NumericalError, "pca: eigen-decomposition failed");
  const double dof = centred ? static_cast<double>(N - 1) : static_cast<double>(N);
  out.total_variance = std::max(0.0, eig.eigenvalues().sum()) / dof;
  out.components.resize(X.cols(), k);
  out.variance.resize(k);
  for (int c = 0; c < k; ++c) {
    const Eigen::Index e = N - 1 - c;  // eigenvalues ascend
    const double lambda = std::max(eig.eigenvalues()(e), 0.0);
    out.variance(c) = lambda / dof;
    out.components.col(c) =
        lambda > 0 ? Eigen::VectorXd(Y.transpose() * eig.eigenvectors().col(e) / std::sqrt(lambda))
                   : Eigen::VectorXd::Zero(X.cols());
  }
  return out;
}

void PopulationModelOptions::validate() const {
  SCULPTOR_CHECK(num_subjects >= 3, InvalidArgument,
                 "PopulationModelOptions.num_subjects is {}, expected >= 3", num_subjects);
  SCULPTOR_CHECK(num_shape >= 1 && num_shape <= num_subjects - 1, InvalidArgument,
                 "PopulationModelOptions.num_shape is {}, expected 1..{} (subjects - 1)", num_shape,
                 num_subjects - 1);
  SCULPTOR_CHECK(num_trait >= 1 && num_trait <= num_subjects, InvalidArgument,
                 "PopulationModelOptions.num_trait is {}, expected 1..{} (subjects)", num_trait,
                 num_subjects);
  resolution.validate();
}

SculptorModel build_population_model(const PopulationModelOptions& o) {
  o.validate();
  const int N = o.num_subjects;
  anatomy::AnatomyOptions aopt;
  aopt.resolution = o.resolution;
  aopt.threads = 1;  // subjects run in parallel
  std::vector<anatomy::Subject> pre(N), post(N);
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < N; ++i) {
    const std::uint64_t seed = o.seed + static_cast<std::uint64_t>(i);
    pre[i] = anatomy::generate_subject(anatomy::sample_params(seed), aopt);
    post[i] = anatomy::apply_surgery(
        pre[i], anatomy::sample_plan(seed, anatomy::measure(pre[i]).skeletal_class));
  }
  spdlog::info("default model: {} synthetic subjects (pre- and post-op) generated", N);
  const anatomy::Subject& ref = post[0];
  const int nm = static_cast<int>(ref.mandible.V.rows()),
            nx = static_cast<int>(ref.maxilla.V.rows()), nf = static_cast<int>(ref.face.V.rows());
  const int V = nm + nx + nf;
  Eigen::MatrixXd P(N, 3 * V), D(N, 3 * V);
  for (int i = 0; i < N; ++i) {
    P.row(i) = flatten(post[i]).transpose();
    D.row(i) = (flatten(post[i]) - flatten(pre[i])).transpose();
  }
  const Pca shape = pca(P, o.num_shape, /*centred=*/true);
  const Pca trait = pca(D, o.num_trait, /*centred=*/false);

  SculptorModel m;
  m.name = "sculptor-default";
  m.provenance = fmt::format(
      "built-in default: {} synthetic LUCY subjects (seed {}); shape = PCA of post-op, {} "
      "components "
      "explain {:.1f} %; trait = PCA of post - pre, {} components explain {:.1f} %; W by rule; P = "
      "0",
      N, o.seed, o.num_shape, 100.0 * shape.variance.sum() / shape.total_variance, o.num_trait,
      100.0 * trait.variance.sum() / trait.total_variance);
  m.v_template = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
                     shape.mean.data(), V, 3)
                     .cast<float>();
  // Columns scaled by the standard deviation so that coefficients are ~N(0, 1) (as SMPL/FLAME).
  m.shapedirs = (shape.components * shape.variance.cwiseSqrt().asDiagonal()).cast<float>();
  m.traitdirs = (trait.components * trait.variance.cwiseSqrt().asDiagonal()).cast<float>();
  m.posedirs.setZero(3 * V, kNumPoseFeatures);
  m.posedirs_learned = false;
  m.parts = {{"mandible", 0, nm, ref.mandible.F},
             {"maxilla", nm, nx, ref.maxilla.F},
             {"face", nm + nx, nf, ref.face.F}};

  // W: mandible follows the jaw, maxilla the root; a face vertex blends by how much nearer it is
  // to the mandible than to the maxilla (t = d_maxilla / (d_mandible + d_maxilla)).
  const Eigen::MatrixX3d T = m.v_template.cast<double>();
  const Eigen::MatrixX3d mand = T.topRows(nm), maxi = T.middleRows(nm, nx);
  m.lbs_weights.setZero(V, kNumJoints);
  m.lbs_weights.topRows(nm).col(kJawJoint).setOnes();
  m.lbs_weights.middleRows(nm, nx).col(kRootJoint).setOnes();
#pragma omp parallel for schedule(static)
  for (int v = nm + nx; v < V; ++v) {
    const double dm = std::sqrt(nearest_sq(mand, T.row(v), 3)),
                 dx = std::sqrt(nearest_sq(maxi, T.row(v), 5));
    const float jaw = static_cast<float>(smoothstep(0.4, 0.6, dx / (dm + dx + 1e-9)));
    m.lbs_weights(v, kJawJoint) = jaw;
    m.lbs_weights(v, kRootJoint) = 1.0f - jaw;
  }
  const std::vector<int> left(ref.condyle_left.data(),
                              ref.condyle_left.data() + ref.condyle_left.size());
  const std::vector<int> right(ref.condyle_right.data(),
                               ref.condyle_right.data() + ref.condyle_right.size());
  m.joint_regressor = condyle_midpoint_regressor(V, left, right);

  auto offset = [&](anatomy::Part part) {
    return part == anatomy::Part::Mandible ? 0 : part == anatomy::Part::Maxilla ? nm : nm + nx;
  };
  for (const auto& [name, set] :
       {std::pair{"skeletal", &ref.skeletal}, std::pair{"facial", &ref.facial}}) {
    std::vector<std::string> names;
    std::vector<int> ids;
    for (const anatomy::VertexLandmark& l : *set) {
      names.push_back(l.name);
      ids.push_back(offset(l.part) + l.vertex);
    }
    m.landmarks.push_back(vertex_group(name, names, ids));
  }
  std::vector<std::string> ibug_names;
  std::vector<int> ibug_ids;
  for (Eigen::Index i = 0; i < ref.ibug68.size(); ++i) {
    ibug_names.push_back(fmt::format("ibug_{:02d}", i));
    ibug_ids.push_back(nm + nx + ref.ibug68(i));
  }
  m.landmarks.push_back(vertex_group("ibug68", ibug_names, ibug_ids));
  m.landmarks.push_back(
      vertex_group("condyle_left", std::vector<std::string>(left.size(), "condyle_left"), left));
  m.landmarks.push_back(vertex_group(
      "condyle_right", std::vector<std::string>(right.size(), "condyle_right"), right));
  validate_model(m, "build_population_model");
  return m;
}

std::filesystem::path default_model_path() {
  std::filesystem::path dir;
  if (const char* d = std::getenv("SCULPTOR_CACHE_DIR"); d && *d) {
    dir = d;
  } else if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) {
    dir = std::filesystem::path(x) / "sculptor";
  } else if (const char* h = std::getenv("HOME"); h && *h) {
    dir = std::filesystem::path(h) / ".cache" / "sculptor";
  } else {
    dir = std::filesystem::temp_directory_path() / "sculptor";
  }
  return dir / fmt::format("default_model_v{}.{}_b{}.npz", kModelFormatMajor, kModelFormatMinor,
                           kBuilderVersion);
}

SculptorModel load_default_model() {
  const std::filesystem::path path = default_model_path();
  if (std::filesystem::exists(path)) return load_model(path);
  spdlog::info("default model: not cached yet; building it once into {} (about 15 s)",
               path.string());
  const SculptorModel m = build_population_model();
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create the cache folder: {}",
                 path.parent_path().string(), ec.message());
  save_model(path, m);
  return m;
}

}  // namespace sculptor::learning
