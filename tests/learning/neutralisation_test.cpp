// Per-scan neutralisation inside learn_model (paper eq. E_L): the virtual LUCY's non-neutral
// pre/post scans (jaw slightly open, mild expression; anatomy/nonneutral.hpp) against their
// known neutral scans, with the stage on and off; and no harm on exactly neutral data.
#include <gtest/gtest.h>

#include <Eigen/QR>
#include <chrono>
#include <filesystem>

#include "sculptor/anatomy/nonneutral.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/learning/learn.hpp"
#include "support/test_support.hpp"

namespace sl = sculptor::learning;
namespace sa = sculptor::anatomy;

namespace {

sl::SyntheticDatasetOptions data_options(int n, double nonneutral, std::uint64_t seed) {
  sl::SyntheticDatasetOptions o;
  o.num_subjects = n;
  o.seed = seed;
  o.resolution = sa::AnatomyResolution::coarse();
  o.jaw_open_fraction = 0.25;
  o.expression_fraction = 0.3;
  o.nonneutral_fraction = nonneutral;
  return o;
}

double rms(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return std::sqrt((a - b).squaredNorm() / (static_cast<double>(a.size()) / 3.0));
}

// Mean over the rows of the per-vertex RMS distance of templates to the truth.
double mean_rms(const Eigen::MatrixXd& T, const Eigen::MatrixXd& truth, const std::vector<int>& rows) {
  double s = 0;
  for (int r : rows) s += rms(T.row(r).transpose(), truth.row(r).transpose());
  return s / static_cast<double>(rows.size());
}

// Held-out neutral scans projected onto the model's shape space (least squares in beta): RMS.
double heldout_rms(const sculptor::SculptorModel& m, const Eigen::MatrixXd& X) {
  const Eigen::MatrixXd S = m.shapedirs.cast<double>();
  const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> T = m.v_template.cast<double>();
  const Eigen::VectorXd t = Eigen::Map<const Eigen::VectorXd>(T.data(), T.size());
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(S);
  double s = 0;
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    const Eigen::VectorXd y = X.row(r).transpose() - t;
    s += rms(S * qr.solve(y), y);
  }
  return s / static_cast<double>(X.rows());
}

// Share of the reference's first k components (scaled by their sd) outside the span of `m`'s
// first k: 0 = the same subspace.
double subspace_error(const Eigen::MatrixXf& ref, const Eigen::MatrixXf& m, int k) {
  const Eigen::MatrixXd R = ref.leftCols(k).cast<double>();
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(m.leftCols(k).cast<double>());
  const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(R.rows(), k);
  return (R - Q * (Q.transpose() * R)).norm() / R.norm();
}

// Scan rows of [pre; post] whose scan is non-neutral (bad) or neutral (good).
void split_scans(const sl::RegisteredDataset& d, std::vector<int>& bad, std::vector<int>& good) {
  for (int i = 0; i < d.num_subjects(); ++i) {
    const nlohmann::json& j = d.nonneutral[static_cast<std::size_t>(i)];
    for (int state = 0; state < 2; ++state) {
      const bool nn = !j.empty() && (j["state"] == "post") == (state == 1);
      (nn ? bad : good).push_back(state * d.num_subjects() + i);
    }
  }
}

struct Learned {
  sculptor::SculptorModel model;
  sl::LearnReport report;
};
Learned learn(const sl::RegisteredDataset& d, bool neutralise, int iterations = 3) {
  sl::LearnOptions lo;
  lo.neutralise.iterations = iterations;
  lo.num_shape = 8;
  lo.num_trait = 4;
  lo.neutralise.enabled = neutralise;
  Learned l;
  l.model = sl::learn_model(d, lo, &l.report);
  return l;
}

}  // namespace

TEST(Neutralisation, SyntheticLucyHasNonNeutralScansWithTheirTruth) {
  sl::SyntheticDatasetOptions o = data_options(12, 0.5, 3);
  const sl::RegisteredDataset d = sl::synthetic_dataset(o);
  o.nonneutral_fraction = 0;
  const sl::RegisteredDataset neutral = sl::synthetic_dataset(o);
  ASSERT_EQ(d.pre_neutral.rows(), 12);
  ASSERT_EQ(d.nonneutral.size(), 12u);
  // The neutral truth is the data without non-neutral scans: seeds and other scans unchanged.
  EXPECT_EQ((d.pre_neutral - neutral.pre).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((d.post_neutral - neutral.post).cwiseAbs().maxCoeff(), 0.0);
  ASSERT_EQ(d.posed.size(), neutral.posed.size());
  ASSERT_EQ(d.expressive.size(), neutral.expressive.size());
  int count = 0;
  for (int i = 0; i < d.num_subjects(); ++i) {
    const nlohmann::json& j = d.nonneutral[static_cast<std::size_t>(i)];
    const double pre_moved = (d.pre.row(i) - d.pre_neutral.row(i)).cwiseAbs().maxCoeff();
    const double post_moved = (d.post.row(i) - d.post_neutral.row(i)).cwiseAbs().maxCoeff();
    if (j.empty()) {
      EXPECT_EQ(pre_moved + post_moved, 0.0) << i;
      continue;
    }
    ++count;
    const bool post = j.at("state") == "post";
    EXPECT_GT(post ? post_moved : pre_moved, 0.3) << j.dump();
    EXPECT_EQ(post ? pre_moved : post_moved, 0.0) << j.dump();
    if (j.contains("jaw_pose")) {
      EXPECT_GE(j["jaw_pose"]["opening_deg"].get<double>(), 1.0);
      EXPECT_LE(j["jaw_pose"]["opening_deg"].get<double>(), 4.0);
    }
    EXPECT_TRUE(j.contains("jaw_pose") || j.contains("expression"));
  }
  EXPECT_GE(count, 3);
  EXPECT_LE(count, 9);
  // subset keeps the truth.
  const sl::RegisteredDataset sub = d.subset({2, 0});
  EXPECT_EQ((sub.pre_neutral.row(1) - d.pre_neutral.row(0)).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(sub.nonneutral[0], d.nonneutral[2]);
}

TEST(Neutralisation, LoadDatasetReadsTheTruthFolder) {
  sculptor::test::TempDir tmp;
  sa::AnatomyOptions ao;
  ao.resolution = sa::AnatomyResolution::coarse();
  const sa::Subject neutral = sa::generate_subject(sa::sample_params(5), ao);
  sa::NonNeutralScan nn;
  nn.post = false;
  nn.pose = sa::JawPose{.opening_deg = 3.0};
  for (int i = 0; i < 2; ++i) {
    const auto sd = tmp / fmt::format("subject_{:03d}", i);
    sa::write_subject(sd / "pre", i == 1 ? nn.apply(neutral) : neutral);
    sa::write_subject(sd / "post", neutral);
    if (i == 1) sa::write_subject(sd / "truth" / "pre", neutral);
    std::filesystem::create_directories(sd / "truth");
    sculptor::write_bytes_atomic(sd / "truth" / "nonneutral.json",
                                 (i == 1 ? nn.to_json() : nlohmann::json::object()).dump());
    sculptor::write_bytes_atomic(sd / "plan.json", "{}");
  }
  const sl::RegisteredDataset d = sl::load_dataset(tmp.path());
  ASSERT_EQ(d.pre_neutral.rows(), 2);
  EXPECT_GT((d.pre.row(1) - d.pre_neutral.row(1)).cwiseAbs().maxCoeff(), 1.0);
  EXPECT_LT((d.pre.row(0) - d.pre_neutral.row(1)).cwiseAbs().maxCoeff(), 1e-4);  // float32 PLY
  EXPECT_EQ(d.nonneutral[1]["state"], "pre");
  EXPECT_EQ(d.nonneutral[1]["jaw_pose"]["opening_deg"], 3.0);
  // A bad state names the file.
  sculptor::write_bytes_atomic(tmp / "subject_001" / "truth" / "nonneutral.json", R"({"state": "mid"})");
  const std::string msg = sculptor::test::error_message<sculptor::FormatError>([&] { sl::load_dataset(tmp.path()); });
  EXPECT_NE(msg.find("subject_001/truth/nonneutral.json"), std::string::npos) << msg;
}

TEST(Neutralisation, RemovesMinorPoseAndExpressionBeforeLearning) {
  const auto t0 = std::chrono::steady_clock::now();
  const sl::RegisteredDataset d = sl::synthetic_dataset(data_options(20, 0.5, 11));
  const sl::RegisteredDataset held = sl::synthetic_dataset(data_options(6, 0, 101));
  std::vector<int> bad, good;  // (scan row in [pre; post]) non-neutral / neutral
  split_scans(d, bad, good);
  ASSERT_GE(bad.size(), 6u);
  Eigen::MatrixXd truth(2 * d.num_subjects(), d.pre.cols()), scans(truth.rows(), truth.cols());
  truth << d.pre_neutral, d.post_neutral;
  scans << d.pre, d.post;
  const Learned off = learn(d, false), on = learn(d, true);
  sl::RegisteredDataset td = d;
  td.pre = d.pre_neutral;
  td.post = d.post_neutral;
  const Learned ref = learn(td, false);
  Eigen::MatrixXd templ(truth.rows(), truth.cols());
  templ << on.report.neutral_pre, on.report.neutral_post;

  const double bad_off = mean_rms(scans, truth, bad), bad_on = mean_rms(templ, truth, bad);
  const double good_on = mean_rms(templ, truth, good);
  const double held_off = heldout_rms(off.model, held.post), held_on = heldout_rms(on.model, held.post),
               held_ref = heldout_rms(ref.model, held.post);
  const double sub_off = subspace_error(ref.model.shapedirs, off.model.shapedirs, 4),
               sub_on = subspace_error(ref.model.shapedirs, on.model.shapedirs, 4);
  const double trait_off = subspace_error(ref.model.traitdirs, off.model.traitdirs, 2),
               trait_on = subspace_error(ref.model.traitdirs, on.model.traitdirs, 2);
  std::printf(
      "non-neutral scans (%zu): template RMS to the truth %.4f -> %.4f mm; neutral scans (%zu): 0 -> %.4f mm\n"
      "held-out post-op projection RMS: off %.4f, on %.4f, truth model %.4f mm\n"
      "first 4 shape components outside the truth model's: off %.4f, on %.4f; first 2 trait: off %.4f, on %.4f\n"
      "%.1f s\n",
      bad.size(), bad_off, bad_on, good.size(), good_on, held_off, held_on, held_ref, sub_off, sub_on, trait_off,
      trait_on, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  for (const auto& n : on.report.neutralisation)
    std::printf("  E_vert %.5f E_sreg %.5f unposed %d max %.2f deg phi %.3f moved %.4f mm\n", n.vert, n.sreg,
                n.posed_scans, n.max_jaw_rot_deg, n.mean_phi, n.mean_change_mm);
  for (int r : bad) {
    const nlohmann::json& j = d.nonneutral[static_cast<std::size_t>(r % d.num_subjects())];
    std::printf("  scan %d: %s est %.2f deg phi %.3f\n", r, j.dump().c_str(),
                on.report.neutralisation.back().jaw_rot_deg[static_cast<std::size_t>(r)],
                on.report.neutralisation.back().phi_sum[static_cast<std::size_t>(r)]);
  }
  ASSERT_EQ(on.report.neutralisation.size(), 3u);
  // Fitted jaw rotations of the last iteration against the generator's openings. Measured
  // (PoseFitter, all vertices): jaw only 1.97 -> 1.73, 3.39 -> 2.59, 3.89 -> 3.12, 1.76 -> 1.36 deg
  // (ratios 0.76-0.88); jaw + expression 1.27 -> 1.04, 1.37 -> 0.83, 1.38 -> 0.34; expression only
  // 0.04-0.29 deg. They are low because the pose fit's shape and trait spaces are learned from
  // these same scans and absorb part of the opening (docs/learning.md: the same fit with a model
  // learned from the neutral truth is within 0.3 deg; the alternation converges only slowly). The
  // bounds: jaw-only ratios 0.65-1.10 (measured 0.76-0.88; 1.10 = the truth model's own
  // overestimate, 2.11 for 1.97, with margin), no scan above its truth by more than that model's
  // fit noise (0.3 deg), expression-only scans below min_jaw_rot_deg (not unposed).
  const sl::NeutralisationIteration& last = on.report.neutralisation.back();
  const double min_deg = sl::NeutralisationOptions{}.min_jaw_rot_deg;
  int jaw_only = 0;
  for (int r : bad) {
    const nlohmann::json& j = d.nonneutral[static_cast<std::size_t>(r % d.num_subjects())];
    const double est = last.jaw_rot_deg[static_cast<std::size_t>(r)];
    const double truth = j.contains("jaw_pose") ? j["jaw_pose"]["opening_deg"].get<double>() : 0.0;
    EXPECT_LT(est, truth + 0.3) << "scan " << r << ": " << j.dump();
    if (!j.contains("jaw_pose")) {
      EXPECT_LT(est, min_deg) << "scan " << r << ": " << j.dump();
    } else if (!j.contains("expression")) {
      ++jaw_only;
      EXPECT_GT(est, 0.65 * truth) << "scan " << r << ": " << j.dump();
      EXPECT_LT(est, 1.10 * truth) << "scan " << r << ": " << j.dump();
    }
  }
  EXPECT_GE(jaw_only, 3);
  // Measured (20 coarse subjects, 10 of 40 scans non-neutral): 1.2255 -> 0.5111 mm on them,
  // 0.0814 mm on the neutral ones; held-out 1.5223 -> 1.4986 (truth model 1.5023); subspaces
  // 0.0860 -> 0.0510 (shape), 0.1961 -> 0.0283 (trait).
  EXPECT_LT(bad_on, 0.6 * bad_off);
  EXPECT_LT(good_on, 0.15);
  EXPECT_LT(held_on, held_off);
  EXPECT_LT(sub_on, 0.8 * sub_off);
  EXPECT_LT(trait_on, 0.5 * trait_off);
  EXPECT_FALSE(on.report.neutralisation[0].expression);  // the paper's schedule: pose first
  EXPECT_TRUE(on.report.neutralisation[1].expression);
  EXPECT_GT(on.report.neutralisation[1].expression_columns, 0);
  EXPECT_NE(on.model.provenance.find("neutralised before learning"), std::string::npos);
  EXPECT_NE(on.model.provenance.find("E_vert"), std::string::npos);
  EXPECT_EQ(off.model.provenance.find("neutralised"), std::string::npos);
}

TEST(Neutralisation, DoesNotHarmNeutralData) {
  const auto t0 = std::chrono::steady_clock::now();
  const sl::RegisteredDataset d = sl::synthetic_dataset(data_options(16, 0.0, 11));
  const sl::RegisteredDataset held = sl::synthetic_dataset(data_options(6, 0, 101));
  const Learned off = learn(d, false), on = learn(d, true, 2);
  Eigen::MatrixXd truth(2 * d.num_subjects(), d.pre.cols()), templ(truth.rows(), truth.cols());
  truth << d.pre, d.post;
  templ << on.report.neutral_pre, on.report.neutral_post;
  std::vector<int> all(static_cast<std::size_t>(truth.rows()));
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const double moved = mean_rms(templ, truth, all);
  const double held_off = heldout_rms(off.model, held.post), held_on = heldout_rms(on.model, held.post);
  std::printf("neutral data: templates moved %.4f mm; held-out projection RMS off %.4f, on %.4f mm; %.1f s\n", moved,
              held_off, held_on, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  // Measured with 20 subjects, 3 iterations: 0.0046 mm, 1.4720 -> 1.4721 mm.
  EXPECT_LT(moved, 0.05);
  EXPECT_LT(held_on, 1.01 * held_off);
}

// E_sreg's identity space (NeutralisationOptions.identity_basis): the dataset's own face PCA,
// ICT-FaceKit's identity modes (the paper's choice), or both, on the data of the test above.
TEST(Neutralisation, IdentityBasisChoices) {
  const std::filesystem::path ict = "../shared/data/ict-facekit";
  if (!std::filesystem::exists(ict / "ict_facekit_shapes.npz"))
    GTEST_SKIP() << "ICT-FaceKit not found at " << ict << " (see ../shared/data/README.md)";
  const sl::RegisteredDataset d = sl::synthetic_dataset(data_options(20, 0.5, 11));
  std::vector<int> bad, good;
  split_scans(d, bad, good);
  Eigen::MatrixXd truth(2 * d.num_subjects(), d.pre.cols());
  truth << d.pre_neutral, d.post_neutral;
  using B = sl::NeutralisationOptions::IdentityBasis;
  double bad_rms[3], good_rms[3];
  for (const B b : {B::Dataset, B::IctFaceKit, B::Both}) {
    sl::LearnOptions lo;
    lo.num_shape = 8;
    lo.num_trait = 4;
    lo.neutralise.enabled = true;
    lo.neutralise.identity_basis = b;
    lo.ict_facekit = ict;
    lo.transfer_expressions = false;  // E from the dataset only: the comparison is E_sreg's space
    lo.face_only.count = 0;
    sl::LearnReport rep;
    sl::learn_model(d, lo, &rep);
    Eigen::MatrixXd templ(truth.rows(), truth.cols());
    templ << rep.neutral_pre, rep.neutral_post;
    const int k = static_cast<int>(b);
    bad_rms[k] = mean_rms(templ, truth, bad);
    good_rms[k] = mean_rms(templ, truth, good);
    std::printf("identity basis %d: non-neutral templates %.4f mm, neutral %.4f mm; phi sum mean %.3f\n", k,
                bad_rms[k], good_rms[k], rep.neutralisation.back().mean_phi);
  }
  Eigen::MatrixXd scans(truth.rows(), truth.cols());
  scans << d.pre, d.post;
  const double bad_off = mean_rms(scans, truth, bad);
  // Measured (2026-12-18): non-neutral 1.2255 mm without the stage; 0.5111 / 0.5570 / 0.5655 mm
  // (dataset / ICT / both), neutral 0.0814 / 0.1025 / 0.0677 mm. ICT's identity modes do not span
  // the synthetic faces, so phi takes up part of the identity residual (phi sum 0.213 vs 0.125):
  // the dataset's PCA stays the default.
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(bad_rms[k], 0.6 * bad_off) << k;
    EXPECT_LT(good_rms[k], 0.15) << k;
  }
  EXPECT_LE(bad_rms[0], bad_rms[1]);
}
