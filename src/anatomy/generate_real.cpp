// A subject on real-anatomy templates (issue #16, docs/plans/real-templates.md step C): the
// procedural generator at coarse resolution gives the skeletal configuration of the parameters;
// its move away from the mean subject (AnatomyParams{}) is carried onto the real meshes by
// smooth thin-plate warps, one per part, so the real bones keep their detail and the subject
// measures as its parameters ask.
#include <Eigen/Cholesky>
#include <algorithm>
#include <map>
#include <mutex>
#include <random>

#include "anatomy/generate_real.hpp"
#include "anatomy/per_templates.hpp"
#include "sculptor/anatomy/templates.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/rbf_warp.hpp"
#include "sculptor/core/self_intersection.hpp"
#include "sculptor/core/triangle_bvh.hpp"

namespace sculptor::anatomy::detail {
namespace {

// About this many warp centres per part: the thin-plate solve is dense (O(n^3)), its evaluation
// O(n) per vertex; 250 centres resolve the coarse parts' moves (their vertex spacing is ~3 mm).
constexpr int kCentresPerPart = 250;
// Face vertices of the real head farther than this from the procedural face (the back of the
// head, the neck, the ears' backs) are held in place: the procedural face does not reach there.
constexpr double kFaceReachMm = 20.0;
constexpr int kHeldCentres = 120;

AnatomyOptions driver_options(const AnatomyOptions& o) {
  AnatomyOptions d;
  d.resolution = AnatomyResolution::coarse();
  d.threads = o.threads;
  return d;
}

const Subject& mean_driver(const AnatomyOptions& o) {
  static std::mutex mutex;
  static std::unique_ptr<Subject> mean;
  const std::lock_guard<std::mutex> lock(mutex);
  if (!mean) mean = std::make_unique<Subject>(generate_subject(AnatomyParams{}, driver_options(o)));
  return *mean;
}

std::vector<Eigen::Index> strided(Eigen::Index n, int target) {
  const Eigen::Index stride = std::max<Eigen::Index>(1, n / target);
  std::vector<Eigen::Index> ids;
  for (Eigen::Index i = 0; i < n; i += stride) ids.push_back(i);
  return ids;
}

// The warp that takes `from` (the mean driver part) to `to` (this subject's), same topology,
// plus centres held fixed.
RbfWarp part_warp(const TriMesh& from, const TriMesh& to, const Eigen::MatrixX3d& held, int threads) {
  const std::vector<Eigen::Index> ids = strided(from.V.rows(), kCentresPerPart);
  const Eigen::Index n = static_cast<Eigen::Index>(ids.size()), h = held.rows();
  Eigen::MatrixX3d c(n + h, 3), d = Eigen::MatrixX3d::Zero(n + h, 3);
  for (Eigen::Index k = 0; k < n; ++k) {
    c.row(k) = from.V.row(ids[static_cast<size_t>(k)]);
    d.row(k) = to.V.row(ids[static_cast<size_t>(k)]) - from.V.row(ids[static_cast<size_t>(k)]);
  }
  if (h > 0) c.bottomRows(h) = held;
  RbfWarpOptions o;
  o.threads = threads;
  o.ridge = 1e-6;  // strided centres of a coarse mesh may nearly coincide across the crowns
  return fit_rbf_warp(c, d, o);
}

// Real face vertices the procedural face does not reach, strided: the held centres of the face warp.
Eigen::MatrixX3d held_face_centres(const RealTemplates& t, const Subject& mean) {
  const TriangleBvh bvh(mean.face.V, mean.face.F);
  std::vector<Eigen::Index> far;
  for (Eigen::Index v = 0; v < t.face.mesh.V.rows(); ++v)
    if (bvh.closest_point(t.face.mesh.V.row(v).transpose()).distance > kFaceReachMm) far.push_back(v);
  const std::vector<Eigen::Index> pick = strided(static_cast<Eigen::Index>(far.size()), kHeldCentres);
  Eigen::MatrixX3d held(static_cast<Eigen::Index>(pick.size()), 3);
  for (size_t k = 0; k < pick.size(); ++k)
    held.row(static_cast<Eigen::Index>(k)) = t.face.mesh.V.row(far[static_cast<size_t>(pick[k])]);
  return held;
}

const Eigen::MatrixX3d& held_face(const std::shared_ptr<const RealTemplates>& t, const Subject& mean) {
  return per_templates<Eigen::MatrixX3d>(t, [&](const RealTemplates& r) { return held_face_centres(r, mean); });
}

// The identity is kept off the bones: a face mode may reshape the nose, the lips, the eyes and
// the forehead freely, but where bone lies under the skin it must not change the soft-tissue
// thickness (that comes from the parameters through the driver). So the drawn weights w0 are
// replaced by w = argmin |w - w0|^2 + mu sum_k c_k (n_k . I(w)(f_k))^2 over skin vertices f_k
// with bone within 30 mm (n_k the skin-from-bone direction, c_k falling from 1 at 12 mm to 0
// at 30 mm): w = (I + mu A^T A)^-1 w0, the matrix once per templates.
constexpr double kIdentityStiffness = 100.0;

Eigen::MatrixXd identity_projector(const RealTemplates& t) {
  const TriangleBvh mandible(t.mandible.mesh.V, t.mandible.mesh.F), maxilla(t.maxilla.mesh.V, t.maxilla.mesh.F);
  const Eigen::MatrixX3d& F = t.face.mesh.V;
  const Eigen::Index M = static_cast<Eigen::Index>(t.face.identity.size());
  std::vector<Eigen::RowVectorXd> rows;
  for (const Eigen::Index v : strided(F.rows(), 3000)) {
    const Eigen::Vector3d p = F.row(v).transpose();
    const auto cm = mandible.closest_point(p), cx = maxilla.closest_point(p);
    const auto& c = cm.distance <= cx.distance ? cm : cx;
    const double weight = std::clamp((30.0 - c.distance) / 18.0, 0.0, 1.0);
    if (weight <= 0 || c.distance < 1e-6) continue;
    const Eigen::Vector3d n = (p - c.point) / c.distance;
    Eigen::RowVectorXd r(M);
    for (Eigen::Index m = 0; m < M; ++m) r(m) = std::sqrt(weight) * n.dot(t.face.identity[static_cast<size_t>(m)].row(v).transpose());
    rows.push_back(std::move(r));
  }
  Eigen::MatrixXd A(static_cast<Eigen::Index>(rows.size()), M);
  for (size_t k = 0; k < rows.size(); ++k) A.row(static_cast<Eigen::Index>(k)) = rows[k];
  // Normalised by the anchor count so that the stiffness does not depend on the stride.
  const Eigen::MatrixXd H = Eigen::MatrixXd::Identity(M, M) +
                            (kIdentityStiffness / std::max<double>(1.0, static_cast<double>(rows.size()))) * A.transpose() * A;
  return H.ldlt().solve(Eigen::MatrixXd::Identity(M, M));
}

const Eigen::MatrixXd& projector(const std::shared_ptr<const RealTemplates>& t) {
  return per_templates<Eigen::MatrixXd>(t, [](const RealTemplates& r) { return identity_projector(r); });
}

// The face offset of the identity weights drawn from the params' seed (empty: none).
Eigen::MatrixX3d identity_offset(const std::shared_ptr<const RealTemplates>& tp, const AnatomyParams& p) {
  const RealTemplates& t = *tp;
  if (p.face_identity_seed == 0 || t.face.identity.empty() || p.face_identity_sd <= 0) return {};
  std::mt19937_64 rng(p.face_identity_seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  Eigen::VectorXd w0(static_cast<Eigen::Index>(t.face.identity.size()));
  for (Eigen::Index m = 0; m < w0.size(); ++m) w0(m) = p.face_identity_sd * std::clamp(nd(rng), -2.5, 2.5);
  const Eigen::VectorXd w = projector(tp) * w0;
  Eigen::MatrixX3d d = Eigen::MatrixX3d::Zero(t.face.mesh.V.rows(), 3);
  for (Eigen::Index m = 0; m < w.size(); ++m) d += w(m) * t.face.identity[static_cast<size_t>(m)];
  return d;
}

}  // namespace

Subject generate_real_subject(const AnatomyParams& params, const AnatomyOptions& options) {
  SCULPTOR_CHECK(options.templates != nullptr, InvalidArgument, "generate_real_subject: no templates");
  const RealTemplates& t = *options.templates;
  SCULPTOR_CHECK(t.face.mesh.V.rows() > 0 && t.mandible.mesh.V.rows() > 0 && t.maxilla.mesh.V.rows() > 0,
                 InvalidArgument, "generate_subject: the real templates have an empty part");
  const Subject& mean = mean_driver(options);
  const Subject driver = generate_subject(params, driver_options(options));
  const int threads = options.threads;
  Subject s = subject_of(t);  // landmarks and condyle sets; the meshes are replaced below
  auto warped = [&](const TriMesh& real, const TriMesh& from, const TriMesh& to, const Eigen::MatrixX3d& held) {
    TriMesh m = real;
    m.V += part_warp(from, to, held, threads).displacements(real.V);
    return m;
  };
  s.mandible = warped(t.mandible.mesh, mean.mandible, driver.mandible, {});
  s.maxilla = warped(t.maxilla.mesh, mean.maxilla, driver.maxilla, {});
  s.face = warped(t.face.mesh, mean.face, driver.face, held_face(options.templates, mean));
  // The identity: ICT's face modes, kept off the soft-tissue thickness where bone is near.
  if (const Eigen::MatrixX3d id = identity_offset(options.templates, params); id.rows() > 0) {
    SCULPTOR_CHECK(id.rows() == s.face.V.rows(), InvalidArgument,
                   "generate_subject: the templates' identity modes have {} rows, the face {} vertices",
                   id.rows(), s.face.V.rows());
    s.face.V += id;
  }
  // The driver's face and bones move a little differently (and the template's thinnest tissue
  // is 1 mm): bone that comes out through the skin is covered again; an identity can bring the
  // closed lips through each other by a fraction of a millimetre: pulled apart.
  push_skin_over_bones(s.face, {&s.mandible, &s.maxilla});
  separate_self_intersections(s.face, 0.1, 15);
  s.params = params;
  s.resolution = {static_cast<int>(s.mandible.V.rows()), static_cast<int>(s.maxilla.V.rows()),
                  static_cast<int>(s.face.V.rows())};
  s.templates = options.templates;
  return s;
}

}  // namespace sculptor::anatomy::detail
