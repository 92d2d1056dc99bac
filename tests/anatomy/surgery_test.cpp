#include "sculptor/anatomy/surgery.hpp"

#include <gtest/gtest.h>

#include "sculptor/core/error.hpp"

namespace sculptor::anatomy {
namespace {

Subject coarse_subject(SkeletalClass cls) {
  AnatomyOptions o;
  o.resolution = AnatomyResolution::coarse();
  return generate_subject(sample_params(11, cls), o);
}

Eigen::Vector3d point(const Subject& s, const std::string& name) {
  for (const auto* set : {&s.skeletal, &s.facial})
    for (const VertexLandmark& l : *set)
      if (l.name == name) return landmark_position(s, l);
  ADD_FAILURE() << "no landmark " << name;
  return Eigen::Vector3d::Zero();
}

TEST(Surgery, BssoAdvancementMovesTheDistalSegmentAndTheSoftChinByItsRatio) {
  const Subject pre = coarse_subject(SkeletalClass::II);
  SurgeryPlan plan;
  plan.bsso_mm = 6.0;
  const SoftTissueResponse response;
  const Subject post = apply_surgery(pre, plan, response);
  EXPECT_EQ(post.mandible.F, pre.mandible.F);  // topology kept
  EXPECT_NEAR((point(post, "B_point") - point(pre, "B_point")).z(), 6.0, 1e-9);
  EXPECT_NEAR((point(post, "lower_incisor_edge") - point(pre, "lower_incisor_edge")).z(), 6.0,
              1e-9);
  // The condyles stay in their fossae.
  EXPECT_LT((point(post, "condylion_left") - point(pre, "condylion_left")).norm(), 1e-9);
  // The maxilla does not move.
  EXPECT_EQ(post.maxilla.V, pre.maxilla.V);
  // Soft pogonion follows by the response ratio (exact at the response points) and the lower
  // lip by its own; the forehead does not move.
  EXPECT_NEAR((point(post, "soft_pogonion") - point(pre, "soft_pogonion")).z(), 0.95 * 6.0, 1e-6);
  EXPECT_NEAR((point(post, "labrale_inferius") - point(pre, "labrale_inferius")).z(), 0.7 * 6.0,
              1e-6);
  EXPECT_LT((point(post, "soft_nasion") - point(pre, "soft_nasion")).norm(), 0.05);
  // SNB grows with the advancement, ANB falls.
  EXPECT_GT(measure(post).snb_deg, measure(pre).snb_deg + 2.0);
  EXPECT_LT(measure(post).anb_deg, measure(pre).anb_deg - 2.0);
}

TEST(Surgery, LeFortAdvancementMovesTheMaxillaAndTheNoseByItsRatio) {
  const Subject pre = coarse_subject(SkeletalClass::III);
  SurgeryPlan plan;
  plan.lefort_advance_mm = 4.0;
  plan.lefort_impaction_mm = 2.0;
  const Subject post = apply_surgery(pre, plan);
  const Eigen::Vector3d a = point(post, "A_point") - point(pre, "A_point");
  EXPECT_NEAR(a.z(), 4.0, 1e-9);
  EXPECT_NEAR(a.y(), 2.0, 1e-9);
  EXPECT_LT((point(post, "orbitale_left") - point(pre, "orbitale_left")).norm(), 1e-9);
  EXPECT_EQ(post.mandible.V, pre.mandible.V);
  EXPECT_NEAR((point(post, "pronasale") - point(pre, "pronasale")).z(), 0.25 * 4.0, 1e-6);
  EXPECT_GT(measure(post).sna_deg, measure(pre).sna_deg + 1.0);
}

TEST(Surgery, PlansFitTheClassAndBadPlansAreRefused) {
  Measurements class_ii, class_iii;
  class_ii.skeletal_class = SkeletalClass::II;
  class_ii.overjet_mm = 7.0;
  class_iii.skeletal_class = SkeletalClass::III;
  class_iii.overjet_mm = -3.0;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const SurgeryPlan ii = sample_plan(seed, class_ii);
    EXPECT_GT(ii.bsso_mm, 0.0) << ii.name();
    // The relative movement brings the overjet to 2-3 mm (class I occlusion).
    EXPECT_GE(ii.bsso_mm - ii.lefort_advance_mm, 7.0 - 3.0 - 1e-9) << ii.name();
    EXPECT_LE(ii.bsso_mm - ii.lefort_advance_mm, 7.0 - 2.0 + 1e-9) << ii.name();
    const SurgeryPlan iii = sample_plan(seed, class_iii);
    EXPECT_TRUE(iii.bsso_mm < 0.0 || iii.lefort_advance_mm > 0.0) << iii.name();
    EXPECT_NEAR(iii.lefort_advance_mm - iii.bsso_mm, 3.0 + 2.5, 0.5 + 1e-9) << iii.name();
  }
  SurgeryPlan bad;
  bad.bsso_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(apply_surgery(coarse_subject(SkeletalClass::I), bad), InvalidArgument);
  EXPECT_EQ(SurgeryPlan{}.name(), "none");
}

}  // namespace
}  // namespace sculptor::anatomy
