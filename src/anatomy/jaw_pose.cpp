#include "sculptor/anatomy/jaw_pose.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <map>
#include <mutex>
#include <random>

#include "anatomy/geometry.hpp"
#include "anatomy/per_templates.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor::anatomy {
namespace {

Eigen::Vector3d centroid(const TriMesh& m, const Eigen::VectorXi& ids) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < ids.size(); ++i) c += m.V.row(ids(i)).transpose();
  return c / static_cast<double>(ids.size());
}

double nearest(const Eigen::MatrixX3d& V, const Eigen::RowVector3d& p, int stride) {
  double best = 1e300;
  for (Eigen::Index i = 0; i < V.rows(); i += stride) best = std::min(best, (V.row(i) - p).squaredNorm());
  return std::sqrt(best);
}

}  // namespace

nlohmann::json JawPose::to_json() const {
  return {{"opening_deg", opening_deg}, {"protrusion_mm", protrusion_mm}, {"lateral_mm", lateral_mm}};
}

void JawPose::validate() const {
  SCULPTOR_CHECK(std::isfinite(opening_deg) && opening_deg >= -5 && opening_deg <= 40, InvalidArgument,
                 "JawPose.opening_deg is {}, expected -5..40", opening_deg);
  for (double t : {protrusion_mm, lateral_mm})
    SCULPTOR_CHECK(std::isfinite(t) && std::abs(t) <= 10, InvalidArgument,
                   "JawPose: translation {} mm, expected within +-10 mm", t);
}

Eigen::Vector3d jaw_joint(const Subject& s) {
  SCULPTOR_CHECK(s.condyle_left.size() > 0 && s.condyle_right.size() > 0, InvalidArgument,
                 "jaw_joint: the subject has no condyle vertex sets");
  return 0.5 * (centroid(s.mandible, s.condyle_left) + centroid(s.mandible, s.condyle_right));
}

Eigen::Matrix3d jaw_rotation(const Subject& s, const JawPose& pose) {
  const Eigen::Vector3d axis =
      (centroid(s.mandible, s.condyle_left) - centroid(s.mandible, s.condyle_right)).normalized();
  return Eigen::AngleAxisd(pose.opening_deg * detail::kPi / 180.0, axis).toRotationMatrix();
}

namespace {

FaceJawField jaw_field_of(const TriMesh& face, const TriMesh& mandible, const TriMesh& maxilla) {
  const Eigen::Index n = face.V.rows();
  FaceJawField f;
  f.weight.resize(n);
  f.kappa_mm.resize(n);
#pragma omp parallel for schedule(static)
  for (Eigen::Index v = 0; v < n; ++v) {
    const Eigen::RowVector3d p = face.V.row(v);
    const double dm = nearest(mandible.V, p, 3), dx = nearest(maxilla.V, p, 5);
    const double t = dx / (dm + dx + 1e-9);
    // Wider and softer than the learning's initial rule (smoothstep 0.4..0.6), so that learning
    // has to move W.
    const double w = std::pow(detail::smoothstep(0.25, 0.8, t), 1.3);
    f.weight(v) = w;
    // Stretching bulge strongest in the transition (cheeks, lip corners): 4 w (1 - w) x 40 mm,
    // i.e. ~2.4 mm at 20 degrees of opening (1 - cos 20 deg = 0.06).
    f.kappa_mm(v) = 160.0 * w * (1.0 - w);
  }
  return f;
}

}  // namespace

FaceJawField face_jaw_field(const Subject& subject) {
  // A property of the topology, as the model's W is: computed once per resolution on the
  // default-parameter subject (real templates: on the templates), so vertex v has the same
  // weight in every subject.
  auto checked = [&](const FaceJawField& f) -> const FaceJawField& {
    SCULPTOR_CHECK(f.weight.size() == subject.face.V.rows(), InvalidArgument,
                   "face_jaw_field: the subject's face has {} vertices, its topology gives {}",
                   subject.face.V.rows(), f.weight.size());
    return f;
  };
  if (subject.templates)
    return checked(detail::per_templates<FaceJawField>(subject.templates, [](const RealTemplates& t) {
      return jaw_field_of(t.face.mesh, t.mandible.mesh, t.maxilla.mesh);
    }));
  static std::mutex mutex;
  static std::map<std::array<int, 3>, FaceJawField> cache;
  const std::lock_guard<std::mutex> lock(mutex);
  const AnatomyResolution& r = subject.resolution;
  const std::array<int, 3> key{r.mandible_vertices, r.maxilla_vertices, r.face_vertices};
  if (const auto it = cache.find(key); it != cache.end()) return checked(it->second);
  AnatomyOptions ao;
  ao.resolution = r;
  const Subject s = generate_subject(AnatomyParams{}, ao);
  return checked(cache.emplace(key, jaw_field_of(s.face, s.mandible, s.maxilla)).first->second);
}

Subject pose_jaw(const Subject& neutral, const JawPose& pose) {
  pose.validate();
  Subject s = neutral;
  const Eigen::Vector3d J = jaw_joint(neutral);
  const Eigen::Matrix3d R = jaw_rotation(neutral, pose);
  const Eigen::Vector3d t(pose.lateral_mm, 0.0, pose.protrusion_mm);
  auto jaw = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d { return R * (x - J) + J + t; };
  for (Eigen::Index v = 0; v < s.mandible.V.rows(); ++v)
    s.mandible.V.row(v) = jaw(neutral.mandible.V.row(v).transpose()).transpose();
  const FaceJawField field = face_jaw_field(neutral);
  const Eigen::MatrixX3d N = per_vertex_normals(neutral.face.V, neutral.face.F);
  const double stretch = 1.0 - R(1, 1);
  for (Eigen::Index v = 0; v < s.face.V.rows(); ++v) {
    // The corrective is applied before skinning, as the model's P (R - I) term is.
    const Eigen::Vector3d x =
        neutral.face.V.row(v).transpose() + field.kappa_mm(v) * stretch * N.row(v).transpose();
    const double w = field.weight(v);
    s.face.V.row(v) = ((1 - w) * x + w * jaw(x)).transpose();
  }
  return s;
}

JawPose sample_jaw_pose(std::uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0x6a61775f706f7365ULL);  // "jaw_pose"
  std::uniform_real_distribution<double> u(0.0, 1.0);
  JawPose p;
  p.opening_deg = 4.0 + 21.0 * u(rng);
  p.protrusion_mm = -1.0 + 4.0 * u(rng);
  p.lateral_mm = -1.5 + 3.0 * u(rng);
  return p;
}

bool has_jaw_open_scan(std::uint64_t seed, double fraction) {
  std::mt19937_64 rng(seed ^ 0x6f70656e5f736361ULL);  // "open_sca"
  return std::uniform_real_distribution<double>(0.0, 1.0)(rng) < fraction;
}

}  // namespace sculptor::anatomy
