// Jaw-open scans: the generator has the model's LBS + corrective structure, and learning W and P
// from such scans reproduces held-out poses.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "sculptor/anatomy/jaw_pose.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/learning/learn.hpp"
#include "learning/model_posed.hpp"
#include "sculptor/model/evaluate.hpp"

namespace sl = sculptor::learning;
namespace sa = sculptor::anatomy;

namespace {

sa::Subject coarse_subject(std::uint64_t seed) {
  sa::AnatomyOptions ao;
  ao.resolution = sa::AnatomyResolution::coarse();
  return sa::generate_subject(sa::sample_params(seed), ao);
}

using sculptor::test::model_posed;

}  // namespace

TEST(JawPose, GeneratorIsTheModelsSkinningWithCorrectives) {
  const sa::Subject s = coarse_subject(4);
  sa::JawPose pose;
  pose.opening_deg = 18;
  pose.protrusion_mm = 2;
  pose.lateral_mm = -1;
  const sa::Subject open = sa::pose_jaw(s, pose);
  EXPECT_TRUE(open.maxilla.V == s.maxilla.V);
  // The mandible moved rigidly: pairwise distances kept.
  EXPECT_NEAR((open.mandible.V.row(0) - open.mandible.V.row(500)).norm(),
              (s.mandible.V.row(0) - s.mandible.V.row(500)).norm(), 1e-9);
  const double chin_drop = s.mandible.V.col(1).minCoeff() - open.mandible.V.col(1).minCoeff();
  EXPECT_GT(chin_drop, 5.0);  // 18 degrees about the condyles lowers menton by centimetres

  // A model with the generator's own W and P reproduces the scan.
  sl::SyntheticDatasetOptions o;
  o.num_subjects = 4;
  o.resolution = sa::AnatomyResolution::coarse();
  o.jaw_open_fraction = 0;
  sl::LearnOptions lo;
  lo.num_shape = 2;
  lo.num_trait = 2;
  sculptor::SculptorModel m = sl::learn_model(sl::synthetic_dataset(o), lo);
  const int nm = s.mandible.num_vertices(), nx = s.maxilla.num_vertices();
  const sa::FaceJawField field = sa::face_jaw_field(s);
  const sculptor::TriMesh& face = s.face;
  const Eigen::MatrixX3d N = sculptor::per_vertex_normals(face.V, face.F);
  m.posedirs.setZero(3 * m.num_vertices(), sculptor::kNumPoseFeatures);
  for (Eigen::Index v = 0; v < face.V.rows(); ++v) {
    const Eigen::Index g = nm + nx + v;
    m.lbs_weights(g, sculptor::kJawJoint) = static_cast<float>(field.weight(v));
    m.lbs_weights(g, sculptor::kRootJoint) = static_cast<float>(1 - field.weight(v));
    for (int c = 0; c < 3; ++c) m.posedirs(3 * g + c, 4) = static_cast<float>(-field.kappa_mm(v) * N(v, c));  // (R - I)_yy
  }
  const Eigen::Vector3d t(pose.lateral_mm, 0, pose.protrusion_mm);
  const Eigen::VectorXd got = model_posed(m, sl::flatten(s), sa::jaw_rotation(s, pose), t);
  const Eigen::VectorXd want = sl::flatten(open);
  EXPECT_LT((got - want).cwiseAbs().maxCoeff(), 1e-3);  // float32 model arrays
}

TEST(PoseLearning, LearnedWAndPReproduceHeldOutJawOpenScans) {
  sl::SyntheticDatasetOptions o;
  o.num_subjects = 24;
  o.resolution = sa::AnatomyResolution::coarse();
  o.jaw_open_fraction = 0.5;
  const sl::RegisteredDataset d = sl::synthetic_dataset(o);
  ASSERT_GE(d.posed.size(), 6u);
  sl::LearnOptions lo;
  lo.num_shape = 10;
  lo.num_trait = 5;
  lo.learn_pose = false;
  const sculptor::SculptorModel rule = sl::learn_model(d, lo);
  sculptor::SculptorModel learned = rule;
  const sl::PoseLearningReport rep = sl::learn_skinning_and_correctives(learned, d);
  ASSERT_GE(rep.energy.size(), 2u);
  for (std::size_t i = 1; i < rep.energy.size(); ++i) EXPECT_LE(rep.energy[i], rep.energy[i - 1] * (1 + 1e-12));
  EXPECT_LT(rep.face_rms_mm.back(), 0.2 * rep.face_rms_mm.front());
  EXPECT_TRUE(learned.posedirs_learned);

  // A new subject and pose, not seen in learning.
  const sa::Subject s = coarse_subject(999);
  sa::JawPose pose;
  pose.opening_deg = 15;
  pose.protrusion_mm = 1;
  const Eigen::VectorXd want = sl::flatten(sa::pose_jaw(s, pose));
  const Eigen::Vector3d t(0, 0, 1);
  const Eigen::Matrix3d R = sa::jaw_rotation(s, pose);
  const Eigen::VectorXd x = sl::flatten(s);
  const int face0 = 3 * d.part("face").first_vertex;
  auto face_rms = [&](const sculptor::SculptorModel& m) {
    const Eigen::VectorXd got = model_posed(m, x, R, t);
    return std::sqrt((got - want).tail(got.size() - face0).squaredNorm() / ((got.size() - face0) / 3.0));
  };
  const double e_rule = face_rms(rule), e_learned = face_rms(learned);
  EXPECT_LT(e_learned, 0.3 * e_rule) << "rule " << e_rule << " mm, learned " << e_learned << " mm";
  EXPECT_LT(e_learned, 0.5);
}
