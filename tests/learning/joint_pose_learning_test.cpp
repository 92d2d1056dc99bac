// E_F (paper, "Learning on FaceScape"): W and P learned jointly with each scan's beta, gamma and
// jaw pose, the personal templates unknown; and the collision term that keeps the face outside
// the skull.
#include "sculptor/learning/joint_pose_learning.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "sculptor/anatomy/jaw_pose.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/learning/learn.hpp"
#include "learning/model_posed.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/model/evaluate.hpp"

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

namespace {

// The 8-subject case both collision tests use (generated once).
const sl::RegisteredDataset& jaw_open_8() {
  static const sl::RegisteredDataset d = jaw_open_dataset(8);
  return d;
}

// Every face vertex of a scan within 8 mm of the skull moved depth_mm behind its closest skull
// point (along the interpolated normal there).
Eigen::VectorXd pushed_into_skull(const sl::RegisteredDataset& d, const Eigen::VectorXd& scan,
                                  double depth_mm, int& pushed) {
  const sculptor::ModelPart& mand = d.part("mandible");
  const sculptor::ModelPart& maxi = d.part("maxilla");
  const sculptor::ModelPart& face = d.part("face");
  sculptor::TriMesh bone;
  bone.V.resize(mand.num_vertices + maxi.num_vertices, 3);
  for (int v = 0; v < bone.V.rows(); ++v) bone.V.row(v) = scan.segment<3>(3 * v).transpose();
  bone.F.resize(mand.faces.rows() + maxi.faces.rows(), 3);
  bone.F << mand.faces, maxi.faces.array() + mand.num_vertices;
  const sculptor::SurfaceIndex index(bone);
  Eigen::VectorXd y = scan;
  for (int v = 0; v < face.num_vertices; ++v) {
    const int g = face.first_vertex + v;
    const sculptor::SurfacePoint sp = index.closest_point(y.segment<3>(3 * g));
    if (sp.distance > 8.0 || sp.on_boundary) continue;
    y.segment<3>(3 * g) = sp.point - depth_mm * sp.normal;
    ++pushed;
  }
  return y;
}

}  // namespace

// Targets pushed 0.75 mm into the skull: without E_col the learned face follows them into the bone,
// with lambda_col = 50 it stays outside but for a few hundredths of a millimetre.
TEST(JointPoseLearning, CollisionTermRemovesPenetration) {
  const sl::RegisteredDataset& d = jaw_open_8();
  ASSERT_GE(d.posed.size(), 3u);
  const sculptor::SculptorModel rule = rule_model(d, 6, 4);
  std::vector<Eigen::VectorXd> scans;
  int pushed = 0;
  for (const sl::PosedScan& p : d.posed) {
    const sl::Penetration clean = sl::face_penetration(rule, p.vertices);
    std::printf("clean jaw-open scan: %d face vertices inside the skull, max %.3f mm\n",
                clean.count, clean.max_depth_mm);
    const int before = pushed;
    const Eigen::VectorXd y = pushed_into_skull(d, p.vertices, 0.75, pushed);
    const sl::Penetration pen = sl::face_penetration(rule, y);
    std::printf("pushed scan: %d of %d moved vertices inside the skull, max %.3f mm\n", pen.count,
                pushed - before, pen.max_depth_mm);
    EXPECT_GT(pen.count, 0);
    EXPECT_GT(pen.max_depth_mm, 0.5);
    scans.push_back(y);
  }
  ASSERT_GT(pushed, 20);
  auto learn = [&](double lambda_col) {
    sculptor::SculptorModel m = rule;
    sl::JointPoseOptions o;
    o.lambda_collision = lambda_col;
    o.max_rounds = 3;  // per-scan, then two joint rounds (a third changed E_F by < 0.1 %)
    const sl::JointPoseReport rep = sl::learn_pose_jointly(m, scans, o);
    sl::Penetration worst;
    for (const sl::ScanPoseFit& f : rep.fits) {
      const sl::Penetration p = sl::face_penetration(rule, f.posed_vertices);
      worst.count += p.count;
      worst.max_depth_mm = std::max(worst.max_depth_mm, p.max_depth_mm);
      worst.sum_squared_depth_mm2 += p.sum_squared_depth_mm2;
    }
    std::printf(
        "lambda_col %.0f: %d face vertices inside the skull, max %.3f mm, sum of squared depths "
        "%.4f mm2 (%d targets pushed)\n",
        lambda_col, worst.count, worst.max_depth_mm, worst.sum_squared_depth_mm2, pushed);
    return worst;
  };
  const sl::Penetration without = learn(0.0), with = learn(50.0);
  // Measured with the exact inside test (8 coarse subjects, 4 scans, 131 targets moved, 99 of them
  // inside; 3 rounds): 12 -> 4 vertices inside, sum of squared depths 0.788 -> 0.0005 mm2,
  // deepest 0.410 -> 0.018 mm (5 rounds: 12 -> 8, 0.776 -> 0.002 mm2, 0.411 -> 0.029 mm).
  // (The tangent-plane test this replaced read 34 -> 30 vertices, 164.9 -> 18.9 mm2, 7.5 -> 3.3
  // mm: near thin bone it counted vertices outside the bone as deep inside.)
  EXPECT_GE(without.count, 5);
  EXPECT_GT(without.max_depth_mm, 0.3);
  EXPECT_LT(with.sum_squared_depth_mm2, 0.05 * without.sum_squared_depth_mm2);
  EXPECT_LT(with.max_depth_mm, 0.25 * without.max_depth_mm);
}

// face_penetration's inside test (ray-cast winding number, core/triangle_bvh.hpp) against the
// generalised winding number summed over every skull triangle (solid angles, Van Oosterom &
// Strackee) with the nearest skull point by brute force: the same vertices and depths, on a
// clean jaw-open scan and the same scan with their face vertices near the skull pushed 0.75 and
// 1.5 mm behind it (deeper than thin bone: some come out on the far side, outside again). The
// skull meshes are closed (no boundary edge), which both need.
TEST(JointPoseLearning, PenetrationCountMatchesTheBruteForceWindingNumber) {
  const sl::RegisteredDataset& d = jaw_open_8();
  ASSERT_GE(d.posed.size(), 2u);
  const sculptor::SculptorModel rule = rule_model(d, 4, 3);
  const sculptor::ModelPart& mand = d.part("mandible");
  const sculptor::ModelPart& maxi = d.part("maxilla");
  const sculptor::ModelPart& face = d.part("face");
  for (const sculptor::ModelPart* p : {&mand, &maxi}) {
    const std::vector<bool> boundary = sculptor::boundary_vertex_mask(p->faces, p->num_vertices);
    EXPECT_EQ(std::count(boundary.begin(), boundary.end(), true), 0) << p->name;
  }
  Eigen::MatrixX3i F(mand.faces.rows() + maxi.faces.rows(), 3);
  F << mand.faces, maxi.faces.array() + mand.num_vertices;
  int inside_pushed = 0;
  const double far = 10.0;  // face_penetration's search distance
  for (std::size_t i = 0; i < 1; ++i)
    for (const double depth : {0.0, 0.75, 1.5}) {
      int pushed = 0;
      const Eigen::VectorXd y = depth > 0
                                    ? pushed_into_skull(d, d.posed[i].vertices, depth, pushed)
                                    : d.posed[i].vertices;
      auto vtx = [&](int k) { return Eigen::Vector3d(y.segment<3>(3 * k)); };
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
      for (int v = 0; v < mand.num_vertices + maxi.num_vertices; ++v) {
        lo = lo.cwiseMin(vtx(v));
        hi = hi.cwiseMax(vtx(v));
      }
      int count = 0;
      double max_depth = 0;
      for (int v = face.first_vertex; v < face.first_vertex + face.num_vertices; ++v) {
        const Eigen::Vector3d q = vtx(v);
        // Outside the skull's box grown by the search distance: neither inside nor counted.
        if ((q.array() < lo.array() - far).any() || (q.array() > hi.array() + far).any()) continue;
        double omega = 0, nearest = 1e300;
        for (Eigen::Index f = 0; f < F.rows(); ++f) {
          const Eigen::Vector3d a = vtx(F(f, 0)) - q, b = vtx(F(f, 1)) - q, c = vtx(F(f, 2)) - q;
          const double la = a.norm(), lb = b.norm(), lc = c.norm();
          omega += 2 * std::atan2(a.dot(b.cross(c)),
                                  la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
          Eigen::Vector3d bary;
          nearest = std::min(
              nearest,
              (sculptor::closest_point_on_triangle(q, vtx(F(f, 0)), vtx(F(f, 1)), vtx(F(f, 2)), bary) - q)
                  .norm());
        }
        if (omega / (4 * M_PI) > 0.5 && nearest <= far) {
          ++count;
          max_depth = std::max(max_depth, nearest);
        }
      }
      const sl::Penetration pen = sl::face_penetration(rule, y);
      std::printf("jaw-open scan of subject %d, %d vertices pushed %.2f mm: %d face vertices inside "
                  "the skull (brute force %d), deepest %.3f mm (brute force %.3f)\n",
                  d.posed[i].subject, pushed, depth, pen.count, count, pen.max_depth_mm, max_depth);
      EXPECT_EQ(pen.count, count);
      EXPECT_NEAR(pen.max_depth_mm, max_depth, 1e-9);
      if (depth > 0) inside_pushed += count;
    }
  // The check needs vertices that end inside: measured 3 + 3 of 13 moved vertices (anatomy
  // builder 12; 6 + 6 of 16 with builder 9).
  EXPECT_GE(inside_pushed, 4);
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
