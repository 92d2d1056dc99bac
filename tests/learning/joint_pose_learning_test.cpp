// E_F (paper, "Learning on FaceScape"): W and P learned jointly with each scan's beta, gamma and
// jaw pose, the personal templates unknown; and the collision term that keeps the face outside
// the skull.
#include "sculptor/learning/joint_pose_learning.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "sculptor/anatomy/jaw_pose.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/learning/learn.hpp"
#include "learning/model_posed.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/registration/surface_index.hpp"

namespace sl = sculptor::learning;
namespace sa = sculptor::anatomy;

namespace {

sl::RegisteredDataset jaw_open_dataset(int subjects) {
  sl::SyntheticDatasetOptions o;
  o.num_subjects = subjects;
  o.resolution = sa::AnatomyResolution::coarse();
  o.jaw_open_fraction = 0.5;
  o.expression_fraction = 0;
  o.nonneutral_fraction = 0;  // these tests measure against exactly neutral pre/post scans
  return sl::synthetic_dataset(o);
}

sculptor::SculptorModel rule_model(const sl::RegisteredDataset& d, int shape = 10, int trait = 5) {
  sl::LearnOptions lo;
  lo.num_shape = shape;
  lo.num_trait = trait;
  lo.learn_pose = false;
  return sl::learn_model(d, lo);
}

using sculptor::test::model_posed;

double face_rms(const Eigen::VectorXd& a, const Eigen::VectorXd& b, int face0) {
  const Eigen::Index n = a.size() - 3 * face0;
  return std::sqrt((a.tail(n) - b.tail(n)).squaredNorm() / (n / 3.0));
}

}  // namespace

TEST(JointPoseLearning, UnknownTemplatesApproachTheKnownTemplatePath) {
  const sl::RegisteredDataset d = jaw_open_dataset(16);
  ASSERT_GE(d.posed.size(), 6u);
  const sculptor::SculptorModel rule = rule_model(d);
  sculptor::SculptorModel known = rule, joint = rule;
  sl::learn_skinning_and_correctives(known, d);
  const sl::JointPoseReport rep = sl::learn_pose_jointly(joint, d);
  ASSERT_GE(rep.energy.size(), 3u);
  // Every round lowers E_F (the collision pairs are found again between rounds; here E_col is ~0).
  for (std::size_t i = 1; i < rep.energy.size(); ++i)
    EXPECT_LE(rep.energy[i].total(), rep.energy[i - 1].total() * (1 + 1e-3)) << "round " << i;
  EXPECT_TRUE(joint.posedirs_learned);
  const int face0 = d.part("face").first_vertex;
  // The recovered personal templates: near the true post-op scans (never given to E_F).
  double template_rms = 0;
  for (std::size_t s = 0; s < d.posed.size(); ++s)
    template_rms +=
        face_rms(rep.fits[s].template_vertices, d.post.row(d.posed[s].subject).transpose(), face0);
  template_rms /= static_cast<double>(d.posed.size());

  // A new subject and pose, not seen in learning: the learned W and P applied to its template.
  sa::AnatomyOptions ao;
  ao.resolution = sa::AnatomyResolution::coarse();
  const sa::Subject s = sa::generate_subject(sa::sample_params(999), ao);
  sa::JawPose pose;
  pose.opening_deg = 15;
  pose.protrusion_mm = 1;
  const Eigen::VectorXd want = sl::flatten(sa::pose_jaw(s, pose));
  const Eigen::Matrix3d R = sa::jaw_rotation(s, pose);
  const Eigen::Vector3d t(0, 0, 1);
  const Eigen::VectorXd x = sl::flatten(s);
  const double e_rule = face_rms(model_posed(rule, x, R, t), want, face0);
  const double e_known = face_rms(model_posed(known, x, R, t), want, face0);
  const double e_joint = face_rms(model_posed(joint, x, R, t), want, face0);
  std::printf(
      "held-out face RMS: rule %.4f, known templates %.4f, joint E_F %.4f mm; posed-scan fit %.4f "
      "-> %.4f mm; "
      "recovered templates' face RMS %.4f mm; rounds %zu\n",
      e_rule, e_known, e_joint, rep.face_rms_mm.front(), rep.face_rms_mm.back(), template_rms,
      rep.energy.size() - 1);
  // Measured (16 coarse subjects, 10 shape + 5 trait): rule 3.30, known 0.142, joint 0.434 mm.
  // Tolerance: within 0.35 mm of the known-template path. The gap is the recovered templates'
  // error (0.75 mm face RMS: 15 components cannot hold each subject's face) that W and P absorb.
  EXPECT_LT(e_joint, e_known + 0.35) << "rule " << e_rule << ", known " << e_known;
  EXPECT_LT(e_joint, 0.2 * e_rule);
}

// Targets pushed 0.75 mm into the skull: without E_col the learned face follows them into the bone,
// with lambda_col = 50 most of it stays outside.
TEST(JointPoseLearning, CollisionTermRemovesPenetration) {
  const sl::RegisteredDataset d = jaw_open_dataset(8);
  ASSERT_GE(d.posed.size(), 3u);
  const sculptor::SculptorModel rule = rule_model(d, 6, 4);
  const sculptor::ModelPart& mand = d.part("mandible");
  const sculptor::ModelPart& maxi = d.part("maxilla");
  const sculptor::ModelPart& face = d.part("face");
  std::vector<Eigen::VectorXd> scans;
  int pushed = 0;
  for (const sl::PosedScan& p : d.posed) {
    const sl::Penetration clean = sl::face_penetration(rule, p.vertices);
    std::printf("clean jaw-open scan: %d face vertices behind the skull, max %.3f mm\n",
                clean.count, clean.max_depth_mm);
    sculptor::TriMesh bone;
    bone.V.resize(mand.num_vertices + maxi.num_vertices, 3);
    for (int v = 0; v < bone.V.rows(); ++v)
      bone.V.row(v) = p.vertices.segment<3>(3 * v).transpose();
    bone.F.resize(mand.faces.rows() + maxi.faces.rows(), 3);
    bone.F << mand.faces, maxi.faces.array() + mand.num_vertices;
    const sculptor::registration::SurfaceIndex index(bone);
    Eigen::VectorXd y = p.vertices;
    for (int v = 0; v < face.num_vertices; ++v) {
      const int g = face.first_vertex + v;
      const sculptor::registration::SurfacePoint sp = index.closest_point(y.segment<3>(3 * g));
      if (sp.distance > 8.0 || sp.on_boundary) continue;
      // Less than half the thinnest bone (alveolar process, ramus): deeper, the closest point
      // flips to the far side and the point reads as outside again.
      y.segment<3>(3 * g) = sp.point - 0.75 * sp.normal;
      ++pushed;
    }
    const sl::Penetration pen = sl::face_penetration(rule, y);
    EXPECT_GT(pen.count, 0);
    EXPECT_GT(pen.max_depth_mm, 0.5);
    scans.push_back(y);
  }
  ASSERT_GT(pushed, 20);
  auto learn = [&](double lambda_col) {
    sculptor::SculptorModel m = rule;
    sl::JointPoseOptions o;
    o.lambda_collision = lambda_col;
    const sl::JointPoseReport rep = sl::learn_pose_jointly(m, scans, o);
    sl::Penetration worst;
    for (const sl::ScanPoseFit& f : rep.fits) {
      const sl::Penetration p = sl::face_penetration(rule, f.posed_vertices);
      worst.count += p.count;
      worst.max_depth_mm = std::max(worst.max_depth_mm, p.max_depth_mm);
      worst.sum_squared_depth_mm2 += p.sum_squared_depth_mm2;
    }
    std::printf(
        "lambda_col %.0f: %d face vertices behind the skull, max %.3f mm, sum of squared depths "
        "%.3f mm2 (%d "
        "targets pushed)\n",
        lambda_col, worst.count, worst.max_depth_mm, worst.sum_squared_depth_mm2, pushed);
    return worst;
  };
  const sl::Penetration without = learn(0.0), with = learn(50.0);
  // Measured (8 coarse subjects, 4 scans, 131 targets): sum of squared depths 164.9 -> 18.9 mm2,
  // 34 -> 30 vertices, deepest 7.5 -> 3.3 mm. Not all: the pairs are found again between rounds,
  // and a vertex near thin bone whose closest point flips to the far side escapes the round it
  // flips in (docs/learning.md).
  EXPECT_GT(without.max_depth_mm, 0.5);
  EXPECT_LT(with.sum_squared_depth_mm2, 0.4 * without.sum_squared_depth_mm2);
  EXPECT_LT(with.max_depth_mm, without.max_depth_mm);
}

// unpose_scan inverts the model's jaw pose (LBS + correctives) exactly.
TEST(JointPoseLearning, UnposeInvertsTheJawPose) {
  const sl::RegisteredDataset d = jaw_open_dataset(6);
  sculptor::SculptorModel m = rule_model(d, 4, 3);
  // Correctives on the face rows only, as learned models have them (the skull is rigid).
  for (Eigen::Index r = 3 * d.part("face").first_vertex; r < m.posedirs.rows(); ++r)
    for (int k = 0; k < sculptor::kNumPoseFeatures; ++k)
      m.posedirs(r, k) = static_cast<float>(std::sin(0.37 * r + k));
  sculptor::ModelParams p;
  p.shape = Eigen::VectorXf::Constant(3, 0.5f);
  p.jaw_rot = Eigen::Vector3f(0.25f, 0.03f, -0.02f);
  p.jaw_trans = Eigen::Vector3f(0.5f, -0.3f, 1.5f);
  const sculptor::VerticesF posed = sculptor::evaluate(m, p),
                            shaped = sculptor::shaped_template(m, p);
  const Eigen::VectorXd y =
      Eigen::Map<const Eigen::VectorXf>(posed.data(), posed.size()).cast<double>();
  const Eigen::VectorXd want =
      Eigen::Map<const Eigen::VectorXf>(shaped.data(), shaped.size()).cast<double>();
  const Eigen::VectorXd got =
      sl::unpose_scan(m, y, p.jaw_rot.cast<double>(), p.jaw_trans.cast<double>());
  EXPECT_LT((got - want).cwiseAbs().maxCoeff(), 1e-3);  // float32 model arrays
}

// The alternation of the LUCY stage (minor jaw poses fitted and taken out, PCA again) and the
// pose stage: energies per iteration, stops when the total stops decreasing, keeps the best.
TEST(JointPoseLearning, AlternationStopsWhenTheEnergyStopsDecreasing) {
  const sl::RegisteredDataset d = jaw_open_dataset(12);
  sl::LearnOptions lo;
  lo.num_shape = 8;
  lo.num_trait = 4;
  lo.max_alternations = 4;
  sl::LearnReport rep;
  const sculptor::SculptorModel m = sl::learn_model(d, lo, &rep);
  ASSERT_GE(rep.iterations.size(), 2u);
  double best = 1e300;
  for (const sl::LearnIteration& it : rep.iterations) {
    EXPECT_TRUE(std::isfinite(it.total()));
    EXPECT_GT(it.lucy_energy, 0);
    best = std::min(best, it.total());
    std::printf("E_L %.5f + E_F %.5f = %.5f; LUCY scans' jaw poses mean %.3f, max %.3f deg\n",
                it.lucy_energy, it.pose_energy, it.total(), it.mean_jaw_rot_deg,
                it.max_jaw_rot_deg);
  }
  EXPECT_EQ(rep.iterations[static_cast<std::size_t>(rep.kept)].total(), best);
  EXPECT_NE(m.provenance.find("alternation"), std::string::npos);
  // The virtual LUCY's pre/post scans are neutral: the minor poses found are small.
  EXPECT_LT(rep.iterations.front().max_jaw_rot_deg, 2.0);
}
