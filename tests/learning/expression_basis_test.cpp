// Expression basis transfer (ICT-FaceKit -> our face) and neutralisation of expression scans.
#include <gtest/gtest.h>

#include <Eigen/QR>
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/learning/expression_basis.hpp"
#include "sculptor/learning/learn.hpp"
#include "sculptor/learning/neutralise.hpp"
#include "sculptor/model/fit.hpp"

namespace sa = sculptor::anatomy;
namespace sl = sculptor::learning;

namespace {
const std::filesystem::path kIct = "../shared/data/ict-facekit";

const sl::IctFaceKit* ict() {
  static const bool present = std::filesystem::exists(kIct / "ict_facekit_shapes.npz");
  if (!present) return nullptr;
  static const sl::IctFaceKit k = sl::read_ict_facekit(kIct);
  return &k;
}
// A coarse virtual LUCY without jaw-open scans.
sl::SyntheticDatasetOptions coarse_data(int subjects, std::uint64_t seed = 1) {
  sl::SyntheticDatasetOptions o;
  o.num_subjects = subjects;
  o.seed = seed;
  o.resolution = sa::AnatomyResolution::coarse();
  o.jaw_open_fraction = 0.0;
  return o;
}
int index_of(const std::vector<std::string>& names, const std::string& n) {
  return static_cast<int>(std::find(names.begin(), names.end(), n) - names.begin());
}
// Mean per-vertex distance between two 3V vectors over the vertices where `mask` > 0.
double mean_distance(const Eigen::VectorXd& a, const Eigen::VectorXd& b, const Eigen::VectorXd& mask) {
  const Eigen::VectorXd d = (a - b).reshaped(3, a.size() / 3).colwise().norm().transpose();
  return (d.array() * mask.array()).sum() / mask.sum();
}
}  // namespace

TEST(Neutralise, RecoversExactExpressionWeightsAndClampsThem) {
  const int D = 300, k = 4, n = 6;
  std::srand(3);
  sculptor::Pca id;
  id.mean = Eigen::VectorXd::Random(D);
  const Eigen::MatrixXd Q = Eigen::MatrixXd::Random(D, k).householderQr().householderQ() * Eigen::MatrixXd::Identity(D, k);
  id.components = Q;
  id.variance = Eigen::VectorXd::Constant(k, 4.0);
  const Eigen::MatrixXd E = Eigen::MatrixXd::Random(D, n);
  Eigen::VectorXd phi(n);
  phi << 0.1, 0.5, 0.9, 0.0, 1.0, 0.3;
  const Eigen::VectorXd beta = Eigen::VectorXd::Random(k);
  const Eigen::VectorXd x = id.mean + Q * beta + E * phi;
  const sl::Neutralised r = sl::neutralise_face(x, id, E, {1e-9, 1e-9, 5});
  EXPECT_LT((r.phi - phi).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT((r.neutral - (id.mean + Q * beta)).cwiseAbs().maxCoeff(), 1e-4);
  // Weights the data push outside [0, 1] end on the bound.
  Eigen::VectorXd out = phi;
  out(0) = 1.6;
  out(3) = -0.7;
  const sl::Neutralised c = sl::neutralise_face(id.mean + Q * beta + E * out, id, E, {1e-9, 1e-9, 8});
  EXPECT_NEAR(c.phi(0), 1.0, 1e-12);
  EXPECT_NEAR(c.phi(3), 0.0, 1e-12);
  EXPECT_GE(c.phi.minCoeff(), 0.0);
  EXPECT_LE(c.phi.maxCoeff(), 1.0);
  EXPECT_THROW(sl::neutralise_face(x.head(10), id, E), sculptor::InvalidArgument);
}

TEST(ExpressionBasis, IctFaceKitTransfersOntoOurFace) {
  if (!ict()) GTEST_SKIP() << "ICT-FaceKit not found at " << kIct << " (see ../shared/data/README.md)";
  EXPECT_EQ(ict()->names.size(), 53u);
  const sa::Subject s = sa::generate_subject({}, {});
  const sl::ExpressionBasis b = sl::transfer_expressions(s.face, s.ibug68, *ict());
  ASSERT_EQ(b.E.rows(), 3 * s.face.num_vertices());
  ASSERT_EQ(b.E.cols(), 53);
  EXPECT_TRUE(b.E.allFinite());
  const double covered = (b.weight.array() > 0.5).cast<double>().mean();
  std::printf("landmark rms %.2f mm, %.1f %% of face vertices with weight > 0.5\n", b.landmark_rms_mm,
              100 * covered);
  EXPECT_LT(b.landmark_rms_mm, 7.0);  // measured 6.15: ICT's proportions differ from ours
  EXPECT_GT(covered, 0.4);
  // jawOpen drops the lower lip and chin; mouthSmile_L lifts our left mouth corner.
  auto moved = [&](const std::string& name, int vertex) {
    return Eigen::Vector3d(b.E.block<3, 1>(3 * vertex, index_of(b.names, name)));
  };
  for (const auto& l : s.facial) {
    if (l.name == "labrale_inferius") {
      EXPECT_LT(moved("jawOpen", l.vertex).y(), -5.0);
    } else if (l.name == "cheilion_left") {
      EXPECT_GT(moved("mouthSmile_L", l.vertex).y(), 1.0);
    } else if (l.name == "soft_nasion") {
      EXPECT_LT(moved("jawOpen", l.vertex).norm(), 0.5);
    }
  }
}

// Neutralisation with the transferred basis takes most of a smile / pucker / brow raise out of
// a scan whose truth (the neutral post-op face) is known.
TEST(ExpressionBasis, NeutralisationBringsExpressionScansCloserToTheirNeutralFace) {
  if (!ict()) GTEST_SKIP() << "ICT-FaceKit not found at " << kIct << " (see ../shared/data/README.md)";
  sl::SyntheticDatasetOptions o = coarse_data(24, 31);
  o.expression_fraction = 1.0;
  const sl::RegisteredDataset d = sl::synthetic_dataset(o);
  const sculptor::ModelPart& face = d.part("face");
  const Eigen::Index f0 = 3 * face.first_vertex, nf = 3 * face.num_vertices;
  const int train = 20;
  const sculptor::Pca id = sculptor::pca(d.post.topRows(train).middleCols(f0, nf), train - 1, true);
  sa::Subject mean = sa::generate_subject({}, {sa::AnatomyResolution::coarse(), 0, {}});
  for (int v = 0; v < face.num_vertices; ++v) mean.face.V.row(v) = id.mean.segment<3>(3 * v).transpose();
  const sl::ExpressionBasis b = sl::transfer_expressions(mean.face, mean.ibug68, *ict());
  double raw = 0, neutralised = 0;
  for (const sl::PosedScan& e : d.expressive) {
    if (e.subject < train) continue;
    const Eigen::VectorXd x = e.vertices.segment(f0, nf), truth = d.post.row(e.subject).segment(f0, nf).transpose();
    // Over the vertices the expression moved by more than 0.5 mm.
    const Eigen::VectorXd moved =
        ((x - truth).reshaped(3, x.size() / 3).colwise().norm().array() > 0.5).cast<double>().transpose();
    const sl::Neutralised r = sl::neutralise_face(x, id, b.E);
    const double a = mean_distance(x, truth, moved), n = mean_distance(r.neutral, truth, moved);
    const Eigen::VectorXd all = Eigen::VectorXd::Ones(x.size() / 3);
    raw += a;
    neutralised += n;
    std::printf("subject %d %s: %d vertices moved; raw %.3f mm -> neutralised %.3f mm (all vertices %.3f -> %.3f; residual %.2f, |phi| %.2f)\n",
                e.subject, e.truth.dump().c_str(), static_cast<int>(moved.sum()), a, n,
                mean_distance(x, truth, all), mean_distance(r.neutral, truth, all), r.residual_rms_mm, r.phi.sum());
  }
  std::printf("held-out expression scans: mean raw %.3f -> neutralised %.3f mm\n", raw / 4, neutralised / 4);
  // Measured 1.345 -> 1.198 mm (11 %): our synthetic smile/pucker/brow fields are not in ICT's
  // span and the 19-component identity space leaves ~1 mm of residual that phi partly absorbs
  // (docs/learning.md).
  EXPECT_LT(neutralised, 0.95 * raw);
}

TEST(ExpressionBasis, LearnedModelCarriesTheTransferredExpressions) {
  if (!ict()) GTEST_SKIP() << "ICT-FaceKit not found at " << kIct << " (see ../shared/data/README.md)";
  const sl::SyntheticDatasetOptions o = coarse_data(6);
  sl::LearnOptions lo;
  lo.num_shape = -1;
  lo.num_trait = -1;
  lo.ict_facekit = kIct;
  const sculptor::SculptorModel m = sl::learn_model(sl::synthetic_dataset(o), lo);
  EXPECT_EQ(m.num_expression(), 53);
  EXPECT_EQ(m.exprdirs.rows(), 3 * m.parts[2].num_vertices);
  EXPECT_NE(m.provenance.find("ICT-FaceKit"), std::string::npos);
  EXPECT_GT(m.exprdirs.cwiseAbs().maxCoeff(), 5.0f);  // jawOpen moves the chin centimetres
  lo.ict_facekit = "/nonexistent/ict";
  EXPECT_THROW(sl::learn_model(sl::synthetic_dataset(o), lo), sculptor::IoError);
}

// Face-only subjects widen the face space: new ICT identities are reconstructed far better, the
// virtual LUCY's held-out faces a little worse.
TEST(FaceOnly, FaceOnlySubjectsWidenTheFaceSpace) {
  if (!ict()) GTEST_SKIP() << "ICT-FaceKit not found at " << kIct << " (see ../shared/data/README.md)";
  const sl::RegisteredDataset d = sl::synthetic_dataset(coarse_data(24));
  std::vector<int> train, test;
  for (int i = 0; i < d.num_subjects(); ++i) (i < 20 ? train : test).push_back(i);
  sl::LearnOptions lo;
  lo.num_shape = -1;  // all the data gives: 19 components, 29 with the face-only subjects
  lo.num_trait = 10;
  lo.learn_pose = false;
  lo.ict_facekit = kIct;
  lo.transfer_expressions = false;
  const sculptor::SculptorModel narrow = sl::learn_model(d.subset(train), lo);
  lo.face_only.count = 10;
  const sculptor::SculptorModel wide = sl::learn_model(d.subset(train), lo);
  EXPECT_NE(wide.provenance.find("face-only"), std::string::npos);
  // Targets: a new ICT identity on the narrow model's mean face (seed differs from training),
  // and the held-out virtual-LUCY post-op faces.
  Eigen::VectorXi ibug;
  const sl::ExpressionBasis id = sl::transfer_identity(sl::mean_face(narrow, &ibug), ibug, *ict());
  const Eigen::MatrixXd ict_faces = sl::face_only_subjects(narrow, id, {.count = 4, .seed = 99});
  sculptor::FitOptions fo;
  fo.parts = {"face"};
  const sculptor::ModelPart& face = d.part("face");
  const Eigen::Index f0 = 3 * face.first_vertex, nf = 3 * face.num_vertices;
  auto face_error = [&](const sculptor::SculptorModel& m, const Eigen::VectorXd& y) {
    const Eigen::VectorXd x = sculptor::LinearFitter(m, fo).fit(y).vertices;
    return std::sqrt((x - y).segment(f0, nf).squaredNorm() / face.num_vertices);
  };
  double ict_n = 0, ict_w = 0, lucy_n = 0, lucy_w = 0;
  for (Eigen::Index i = 0; i < ict_faces.rows(); ++i) {
    ict_n += face_error(narrow, ict_faces.row(i).transpose()) / 4;
    ict_w += face_error(wide, ict_faces.row(i).transpose()) / 4;
  }
  for (int t : test) {
    lucy_n += face_error(narrow, d.post.row(t).transpose()) / 4;
    lucy_w += face_error(wide, d.post.row(t).transpose()) / 4;
  }
  std::printf("face RMSE, new ICT identities: %.3f -> %.3f mm; held-out LUCY faces: %.3f -> %.3f mm\n",
              ict_n, ict_w, lucy_n, lucy_w);
  // Measured 3.304 -> 1.922 mm and 0.975 -> 1.026 mm. 40 face-only subjects: 1.130 and 1.149 mm
  // (the mean moves toward ICT's faces, so LUCY faces need larger, more penalised coefficients).
  EXPECT_LT(ict_w, 0.7 * ict_n);
  EXPECT_LT(lucy_w, 1.1 * lucy_n);
}
