// The real-template path of generate_subject (src/anatomy/generate_real.cpp), checked for
// consistency: standing on templates that are the procedural mean subject's own meshes, it must
// give back (nearly) what the procedural generator gives at the same parameters. This proves the
// warp carries the skeletal configuration; the real meshes are tested in tests/templates/.
#include <gtest/gtest.h>

#include <chrono>
#include <random>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/jaw_pose.hpp"
#include "sculptor/anatomy/templates.hpp"
#include "sculptor/core/surface_distance.hpp"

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

TEST_F(RealPath, IdentityMovesFaceAndBonesTogether) {
  // A template with one synthetic identity mode: the whole head 5 % wider (x). The bones under
  // the skin must widen with it.
  auto t = std::make_shared<RealTemplates>(*templates);
  Eigen::MatrixX3d wider = Eigen::MatrixX3d::Zero(t->face.mesh.V.rows(), 3);
  wider.col(0) = 0.05 * t->face.mesh.V.col(0);
  t->face.identity = {wider};
  AnatomyOptions o;
  o.templates = t;
  AnatomyParams p;
  const Subject plain = generate_subject(p, o);
  p.face_identity_seed = 7;
  const Subject s = generate_subject(p, o);
  std::mt19937_64 rng(7);
  const double w = std::clamp(std::normal_distribution<double>(0, 1)(rng), -2.5, 2.5);
  EXPECT_LT(((s.face.V - plain.face.V) - w * wider).cwiseAbs().maxCoeff(), 1e-9);
  const Measurements m0 = measure(plain), m1 = measure(s);
  // The bones keep the soft-tissue thickness, so gonion moves outward as the skin over it does:
  // a bit more than 5 % of the bone's own width (the skin lies ~12 mm further out). Measured:
  // +4.98 mm against 5 % x w of the bigonial width = 4.19 mm (ratio 1.19); bounds 1.0-1.4.
  const double expect = 0.05 * w * m0.bigonial_width_mm, got = m1.bigonial_width_mm - m0.bigonial_width_mm;
  EXPECT_GT(got / expect, 1.0);
  EXPECT_LT(got / expect, 1.4);
}

}  // namespace
}  // namespace sculptor::anatomy
