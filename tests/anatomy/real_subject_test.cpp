// The real-template path of generate_subject (src/anatomy/generate_real.cpp), checked for
// consistency: standing on templates that are the procedural mean subject's own meshes, it must
// give back (nearly) what the procedural generator gives at the same parameters. This proves the
// warp carries the skeletal configuration; the real meshes are tested in tests/templates/.
#include <gtest/gtest.h>

#include <chrono>
#include <random>

#include <Eigen/QR>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/jaw_pose.hpp"
#include "sculptor/anatomy/templates.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/core/triangle_bvh.hpp"

namespace sculptor::anatomy {
namespace {

double max_vertex_error(const TriMesh& a, const TriMesh& b) {
  return std::sqrt((a.V - b.V).rowwise().squaredNorm().maxCoeff());
}
// Surface to surface: the procedural maxilla and face are shrink-wrapped, so a vertex id slides
// along the surface between subjects; the shape is what must agree.
double surface_error(const TriMesh& a, const TriMesh& b) { return symmetric_surface_distance(a, b).mean_mm; }

struct RealPath : ::testing::Test {
  static void SetUpTestSuite() {
    AnatomyOptions o;
    o.resolution = AnatomyResolution::coarse();
    templates = std::make_shared<const RealTemplates>(templates_of(generate_subject(AnatomyParams{}, o)));
  }
  static inline std::shared_ptr<const RealTemplates> templates;
};

TEST_F(RealPath, MeanParametersGiveTheTemplatesBack) {
  AnatomyOptions o;
  o.templates = templates;
  const Subject s = generate_subject(AnatomyParams{}, o);
  EXPECT_LT(max_vertex_error(s.mandible, templates->mandible.mesh), 1e-6);
  EXPECT_LT(max_vertex_error(s.maxilla, templates->maxilla.mesh), 1e-6);
  EXPECT_LT(max_vertex_error(s.face, templates->face.mesh), 1e-6);
  EXPECT_EQ(s.templates, templates);
  EXPECT_EQ(s.skeletal.size(), 29u);
  EXPECT_EQ(s.facial.size(), 15u);
}

TEST_F(RealPath, WarpCarriesTheSkeletalClassOntoTheTemplates) {
  AnatomyOptions real, proc;
  real.templates = templates;
  proc.resolution = AnatomyResolution::coarse();
  for (const auto cls : {SkeletalClass::II, SkeletalClass::III}) {
    for (std::uint64_t seed : {3u, 11u}) {
      const AnatomyParams p = sample_params(seed, cls);
      const Subject r = generate_subject(p, real), q = generate_subject(p, proc);
      // Measured (seeds 3 and 11, classes II and III): mean surface distance mandible <= 0.198,
      // maxilla <= 0.219, face <= 0.235 mm; ANB within 0.48 deg (the landmark vertices follow the
      // warp, the procedural A and B points are re-found on the grid). Bounds: measured + ~40 %.
      const double em = surface_error(r.mandible, q.mandible), ex = surface_error(r.maxilla, q.maxilla),
                   ef = surface_error(r.face, q.face);
      EXPECT_LT(em, 0.3) << to_string(cls) << " seed " << seed;
      EXPECT_LT(ex, 0.3) << to_string(cls) << " seed " << seed;
      EXPECT_LT(ef, 0.35) << to_string(cls) << " seed " << seed;
      const Measurements mr = measure(r), mq = measure(q);
      EXPECT_NEAR(mr.anb_deg, mq.anb_deg, 0.7);
      EXPECT_NEAR(mr.snb_deg, mq.snb_deg, 0.7);
      EXPECT_NEAR(mr.bigonial_width_mm, mq.bigonial_width_mm, 0.5);
      EXPECT_NEAR(mr.overjet_mm, mq.overjet_mm, 0.5);
      EXPECT_EQ(mr.skeletal_class, mq.skeletal_class);
    }
  }
}

TEST_F(RealPath, JawFieldComesFromTheTemplates) {
  AnatomyOptions o;
  o.templates = templates;
  const Subject s = generate_subject(sample_params(5), o);
  const FaceJawField f = face_jaw_field(s);
  ASSERT_EQ(f.weight.size(), s.face.V.rows());
  EXPECT_GT(f.weight.maxCoeff(), 0.9);
  EXPECT_LT(f.weight.minCoeff(), 0.1);
  const Subject open = pose_jaw(s, JawPose{15.0, 0.0, 0.0});
  EXPECT_GT(max_vertex_error(open.mandible, s.mandible), 5.0);
}

}  // namespace
}  // namespace sculptor::anatomy

namespace sculptor::anatomy {
namespace {

TEST_F(RealPath, IdentityKeepsOffTheBonesAndTheThickness) {
  // Two synthetic identity modes: the whole head 5 % wider (it changes the soft tissue over the
  // bones), and a 3 mm bulge of the skin farther than 35 mm from any bone (it does not). The first
  // must be damped, the second kept as drawn; the bones never move with the identity.
  auto t = std::make_shared<RealTemplates>(*templates);
  const Eigen::Index n = t->face.mesh.V.rows();
  Eigen::MatrixX3d wider = Eigen::MatrixX3d::Zero(n, 3), bulge = Eigen::MatrixX3d::Zero(n, 3);
  wider.col(0) = 0.05 * t->face.mesh.V.col(0);
  const TriangleBvh mandible(t->mandible.mesh.V, t->mandible.mesh.F), maxilla(t->maxilla.mesh.V, t->maxilla.mesh.F);
  int far = 0;
  for (Eigen::Index v = 0; v < n; ++v) {
    const Eigen::Vector3d p = t->face.mesh.V.row(v).transpose();
    if (std::min(mandible.closest_point(p).distance, maxilla.closest_point(p).distance) > 35.0) {
      bulge(v, 2) = 3.0;
      ++far;
    }
  }
  ASSERT_GT(far, 20);
  t->face.identity = {wider, bulge};
  AnatomyOptions o;
  o.templates = t;
  AnatomyParams p;
  const Subject plain = generate_subject(p, o);
  p.face_identity_seed = 7;
  const Subject s = generate_subject(p, o);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd(0, 1);
  const double w0a = std::clamp(nd(rng), -2.5, 2.5), w0b = std::clamp(nd(rng), -2.5, 2.5);
  // Least squares for the weights the generator used.
  Eigen::MatrixXd B(3 * n, 2);
  B.col(0) = wider.reshaped<Eigen::RowMajor>();
  B.col(1) = bulge.reshaped<Eigen::RowMajor>();
  const Eigen::VectorXd d = (s.face.V - plain.face.V).reshaped<Eigen::RowMajor>();
  const Eigen::Vector2d w = B.colPivHouseholderQr().solve(d);
  EXPECT_LT((B * w - d).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(w(1), w0b, 1e-9);                  // the bulge touches no anchor: kept as drawn
  EXPECT_LT(std::abs(w(0)), 0.05 * std::abs(w0a));  // damped: measured 0.0036 of 0.8727 drawn (0.4 %)
  EXPECT_EQ((s.mandible.V - plain.mandible.V).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((s.maxilla.V - plain.maxilla.V).cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
}  // namespace sculptor::anatomy
