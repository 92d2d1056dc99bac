// Learning from registered datasets: folder round trip, SCULPTOR vs SIMPLE variants, explained
// variance in the model file.
#include <gtest/gtest.h>

#include "sculptor/anatomy/expression.hpp"
#include "sculptor/anatomy/nonneutral.hpp"
#include "sculptor/anatomy/surgery.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/learning/learn.hpp"
#include "sculptor/model/model_io.hpp"
#include "support/test_support.hpp"

namespace sl = sculptor::learning;
namespace sa = sculptor::anatomy;
using sculptor::test::TempDir;

namespace {

sl::SyntheticDatasetOptions small(int n) {
  sl::SyntheticDatasetOptions o;
  o.num_subjects = n;
  o.seed = 7;
  o.resolution = sa::AnatomyResolution::coarse();
  return o;
}

// The folder layout of `sculptor synth population` (cli/synth.cpp), written here directly; with
// `nonneutral` > 0 about that fraction of the subjects has its pre- or post-op scan taken not
// neutral, the neutral meshes and nonneutral.json in truth/, as the command writes them.
void write_population(const std::filesystem::path& dir, int n, std::uint64_t seed,
                      double nonneutral = 0) {
  sa::AnatomyOptions ao;
  ao.resolution = sa::AnatomyResolution::coarse();
  for (int i = 0; i < n; ++i) {
    const auto sd = dir / fmt::format("subject_{:03d}", i);
    const sa::Subject pre = sa::generate_subject(sa::sample_params(seed + i), ao);
    const sa::SurgeryPlan plan = sa::sample_plan(seed + i, sa::measure(pre));
    const sa::Subject post = sa::apply_surgery(pre, plan);
    const auto nn = sa::sample_nonneutral_scan(seed + i, nonneutral);
    sa::write_subject(sd / "pre", nn && !nn->post ? nn->apply(pre) : pre);
    sa::write_subject(sd / "post", nn && nn->post ? nn->apply(post) : post);
    if (nonneutral > 0) {
      if (nn) sa::write_subject(sd / "truth" / (nn->post ? "post" : "pre"), nn->post ? post : pre);
      std::filesystem::create_directories(sd / "truth");
      sculptor::write_bytes_atomic(sd / "truth" / "nonneutral.json",
                                   (nn ? nn->to_json() : nlohmann::json::object()).dump(2));
    }
    sculptor::write_bytes_atomic(sd / "plan.json", plan.to_json().dump());
  }
}

}  // namespace

TEST(Dataset, FolderMatchesTheInMemoryDataset) {
  // Seeds 7, 8, 9 at non-neutral fraction 0.5: some subjects have a non-neutral scan, some not
  // (asserted).
  constexpr double kNonNeutral = 0.5;
  TempDir tmp;
  write_population(tmp.path(), 3, 7, kNonNeutral);
  std::filesystem::create_directories(tmp / "subject_999");  // incomplete: no plan.json, skipped
  const sl::RegisteredDataset disk = sl::load_dataset(tmp.path());
  sl::SyntheticDatasetOptions o = small(3);
  o.nonneutral_fraction = kNonNeutral;
  const sl::RegisteredDataset mem = sl::synthetic_dataset(o);
  ASSERT_EQ(disk.num_subjects(), 3);
  EXPECT_EQ(disk.ids[0], "subject_000");
  ASSERT_EQ(disk.pre.cols(), mem.pre.cols());
  // The data covers both kinds of subject: at least one with a non-neutral scan, one without.
  ASSERT_EQ(mem.nonneutral.size(), 3u);
  int nonneutral = 0;
  for (const nlohmann::json& j : mem.nonneutral) nonneutral += j.empty() ? 0 : 1;
  EXPECT_GE(nonneutral, 1);
  EXPECT_LE(nonneutral, 2);
  EXPECT_GT((mem.pre - mem.pre_neutral).cwiseAbs().maxCoeff() +
                (mem.post - mem.post_neutral).cwiseAbs().maxCoeff(),
            0.3);
  // PLY stores float32: ~1e-5 mm at head scale.
  EXPECT_LT((disk.pre - mem.pre).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((disk.post - mem.post).cwiseAbs().maxCoeff(), 1e-4);
  ASSERT_EQ(disk.pre_neutral.rows(), 3);
  ASSERT_EQ(disk.post_neutral.rows(), 3);
  EXPECT_LT((disk.pre_neutral - mem.pre_neutral).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((disk.post_neutral - mem.post_neutral).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_EQ(disk.nonneutral, mem.nonneutral);
  EXPECT_EQ(disk.plans[1]["bsso_mm"], mem.plans[1]["bsso_mm"]);
  ASSERT_EQ(disk.landmarks.size(), mem.landmarks.size());
  for (std::size_t g = 0; g < disk.landmarks.size(); ++g) {
    EXPECT_EQ(disk.landmarks[g].names, mem.landmarks[g].names);
    EXPECT_TRUE(disk.landmarks[g].vertices == mem.landmarks[g].vertices);
  }
  EXPECT_EQ(disk.condyle_left, mem.condyle_left);
}

TEST(Dataset, ExpressionScansAreReadAndMoveOnlyTheFace) {
  sl::SyntheticDatasetOptions o = small(3);
  o.expression_fraction = 1.0;
  const sl::RegisteredDataset mem = sl::synthetic_dataset(o);
  ASSERT_EQ(mem.expressive.size(), 3u);
  const sculptor::ModelPart& face = mem.part("face");
  for (const sl::PosedScan& e : mem.expressive) {
    const Eigen::VectorXd diff = e.vertices - mem.post.row(e.subject).transpose();
    EXPECT_EQ(diff.head(3 * face.first_vertex).cwiseAbs().maxCoeff(), 0.0);  // bones
    EXPECT_GT(diff.tail(3 * face.num_vertices).cwiseAbs().maxCoeff(), 1.0);   // face moved
    EXPECT_NO_THROW(sa::FaceExpression::from_json(e.truth));
  }
  // On disk: DIR/<subject>/expression/ with expression.json, as `synth population` writes it.
  TempDir tmp;
  write_population(tmp.path(), 2, 7);
  const sa::FaceExpression x{.smile = 0.8};
  const sa::Subject pre = sa::generate_subject(sa::sample_params(8), {sa::AnatomyResolution::coarse(), 0, {}});
  const sa::Subject post = sa::apply_surgery(pre, sa::sample_plan(8, sa::measure(pre)));
  sa::write_subject(tmp / "subject_001" / "expression", sa::express_face(post, x));
  sculptor::write_bytes_atomic(tmp / "subject_001" / "expression" / "expression.json", x.to_json().dump());
  const sl::RegisteredDataset disk = sl::load_dataset(tmp.path());
  ASSERT_EQ(disk.expressive.size(), 1u);
  EXPECT_EQ(disk.expressive[0].subject, 1);
  EXPECT_EQ(disk.expressive[0].truth["smile"], 0.8);
  EXPECT_EQ(disk.subset({1}).expressive.size(), 1u);
  EXPECT_EQ(disk.subset({0}).expressive.size(), 0u);
}

TEST(Dataset, BadFoldersGiveClearErrors) {
  TempDir tmp;
  EXPECT_NE(sculptor::test::error_message<sculptor::IoError>([&] { sl::load_dataset(tmp / "missing"); })
                .find("not a folder"),
            std::string::npos);
  EXPECT_NE(sculptor::test::error_message<sculptor::IoError>([&] { sl::load_dataset(tmp.path()); })
                .find("no subject folders"),
            std::string::npos);
  write_population(tmp.path(), 2, 3);
  // A scan in another topology: the error names the file and both counts.
  sculptor::TriMesh m = sculptor::io::read_mesh(tmp / "subject_001/post/face.ply");
  m.V.conservativeResize(m.V.rows() - 1, 3);
  if (m.UV.rows() > 0) m.UV.conservativeResize(m.V.rows(), 2);  // faces carry their UV layout
  m.F.resize(0, 3);
  sculptor::io::write_mesh(tmp / "subject_001/post/face.ply", m);
  const std::string msg =
      sculptor::test::error_message<sculptor::FormatError>([&] { sl::load_dataset(tmp.path()); });
  EXPECT_NE(msg.find("subject_001/post/face.ply"), std::string::npos) << msg;
  EXPECT_NE(msg.find("registered to one template"), std::string::npos) << msg;
}

TEST(Learn, VariantsHaveThePaperComponentCountsAndExplainedVariance) {
  const sl::RegisteredDataset d = sl::synthetic_dataset(small(6));
  sl::LearnOptions o;
  o.num_shape = -1;
  o.num_trait = -1;
  const sculptor::SculptorModel full = sl::learn_model(d, o);
  EXPECT_EQ(full.num_shape(), 5);  // N - 1
  EXPECT_EQ(full.num_trait(), 6);  // N (uncentred)
  double sum = 0;
  for (double f : full.shape_explained_variance) sum += f;
  EXPECT_NEAR(sum, 1.0, 1e-9);  // all components of the data: everything explained
  for (std::size_t i = 1; i < full.trait_explained_variance.size(); ++i)
    EXPECT_LE(full.trait_explained_variance[i], full.trait_explained_variance[i - 1] + 1e-12);
  // T is the mean of the post-op scans.
  const Eigen::VectorXd mean = d.post.colwise().mean().transpose();
  EXPECT_LT((Eigen::Map<const Eigen::VectorXf>(full.v_template.data(), mean.size()).cast<double>() - mean)
                .cwiseAbs()
                .maxCoeff(),
            1e-3);
  o.variant = sl::ModelVariant::Simple;
  const sculptor::SculptorModel simple = sl::learn_model(d, o);
  EXPECT_EQ(simple.num_shape(), 11);  // 2N - 1: every pre and post scan is a shape sample
  EXPECT_EQ(simple.num_trait(), 0);

  TempDir tmp;
  sculptor::save_model(tmp / "m.npz", full);
  const sculptor::SculptorModel back = sculptor::load_model(tmp / "m.npz");
  EXPECT_EQ(back.shape_explained_variance, full.shape_explained_variance);
  EXPECT_EQ(back.trait_explained_variance, full.trait_explained_variance);

  o.num_shape = 6;  // > N - 1 for SCULPTOR
  o.variant = sl::ModelVariant::Sculptor;
  EXPECT_NE(sculptor::test::error_message<sculptor::InvalidArgument>([&] { sl::learn_model(d, o); })
                .find("num_shape is 6"),
            std::string::npos);
}
