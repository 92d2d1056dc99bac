// Evaluation: metrics, fitting, curves against brute force, plots, and a small full report.
#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <regex>

#include "sculptor/core/file.hpp"
#include "sculptor/eval/curves.hpp"
#include "sculptor/eval/experiments.hpp"
#include "sculptor/model/fit.hpp"
#include "sculptor/eval/metrics.hpp"
#include "sculptor/eval/plot.hpp"
#include "sculptor/eval/report.hpp"
#include "sculptor/learning/learn.hpp"
#include "support/test_support.hpp"

namespace se = sculptor::eval;
namespace sl = sculptor::learning;

namespace {

const sl::RegisteredDataset& small_data() {
  static const sl::RegisteredDataset d = [] {
    sl::SyntheticDatasetOptions o;
    o.num_subjects = 14;
    o.seed = 3;
    o.resolution = sculptor::anatomy::AnatomyResolution::coarse();
    return sl::synthetic_dataset(o);
  }();
  return d;
}

}  // namespace

TEST(Metrics, DistancesOfKnownConfigurations) {
  Eigen::VectorXd a = Eigen::VectorXd::Zero(6), b(6);
  b << 3, 4, 0, 0, 0, 1;
  const Eigen::VectorXd d = se::vertex_distances(a, b);
  EXPECT_DOUBLE_EQ(d(0), 5.0);
  EXPECT_DOUBLE_EQ(d(1), 1.0);
  const sculptor::DistanceStats s = sculptor::distance_stats(d);
  EXPECT_DOUBLE_EQ(s.mean_mm, 3.0);
  EXPECT_DOUBLE_EQ(s.rms_mm, std::sqrt(13.0));
  EXPECT_DOUBLE_EQ(s.max_mm, 5.0);
  // Chamfer / Hausdorff: tests/core/surface_distance_test.cpp.
}

TEST(Metrics, ConfidenceIntervalAndCorrelation) {
  const se::MeanCi c = se::mean_ci95({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(c.mean, 2.5);
  // sd = sqrt(5/3), t(3) = 3.182: half width = 3.182 * sd / 2
  EXPECT_NEAR(c.half_width, 3.182 * std::sqrt(5.0 / 3.0) / 2.0, 1e-12);
  EXPECT_NEAR(se::pearson_correlation({1, 2, 3}, {2, 4, 6}), 1.0, 1e-12);
  EXPECT_NEAR(se::pearson_correlation({1, 2, 3}, {3, 2, 1}), -1.0, 1e-12);
  EXPECT_EQ(se::pearson_correlation({1, 1, 1}, {3, 2, 1}), 0.0);
}

TEST(Fit, RecoversAModelInstanceAndPredictsTheUnseenParts) {
  sl::LearnOptions lo;
  lo.num_shape = 6;
  lo.num_trait = 4;
  const sculptor::SculptorModel m = sl::learn_model(small_data(), lo);
  Eigen::VectorXd beta(6), gamma(4);
  beta << 1.0, -0.5, 0.3, 0.0, 0.8, -1.2;
  gamma << 0.7, -0.4, 0.2, 0.5;
  const Eigen::VectorXd y = Eigen::Map<const Eigen::VectorXf>(m.v_template.data(), 3 * m.num_vertices()).cast<double>() +
                            m.shapedirs.cast<double>() * beta + m.traitdirs.cast<double>() * gamma;
  sculptor::FitOptions fo;
  fo.lambda_shape = fo.lambda_trait = 1e-10;
  fo.parts = {"maxilla", "face"};  // the mandible is predicted
  const sculptor::FitResult r = sculptor::LinearFitter(m, fo).fit(y);
  EXPECT_LT((r.shape - beta).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((r.trait - gamma).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((r.vertices - y).cwiseAbs().maxCoeff(), 1e-2);  // float32 bases
  // Regularisation shrinks the coefficients toward zero.
  fo.lambda_shape = fo.lambda_trait = 10.0;
  EXPECT_LT(sculptor::LinearFitter(m, fo).fit(y).shape.norm(), 0.9 * beta.norm());
  fo.parts = {"skull"};
  EXPECT_THROW(sculptor::LinearFitter(m, fo), sculptor::InvalidArgument);
}

// Compactness and generalization against an explicit leave-one-out PCA; specificity against
// brute-force instances (its random draws differ, so the means agree statistically).
TEST(Curves, MatchBruteForce) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0, 1);
  const int N = 9, D = 60;
  Eigen::MatrixXd X(N, D);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < D; ++j) X(i, j) = n01(rng) * (1.0 + 3.0 * (j % 5 == 0)) + 0.1 * j;
  for (const bool centred : {true, false}) {
    se::CurveOptions co;
    co.specificity_samples = 20000;
    const se::SpaceCurves c = se::space_curves(X, centred, co);
    const int K = centred ? N - 1 : N;
    ASSERT_EQ(static_cast<int>(c.components.size()), K);
    const sculptor::Pca all = sculptor::pca(X, K, centred);
    double cum = 0;
    for (int k = 0; k < K; ++k) {
      cum += all.variance(k);
      EXPECT_NEAR(c.compactness[k], cum / all.total_variance, 1e-9) << k;
    }
    const int kgen = centred ? N - 2 : N - 1;
    for (int k = 1; k <= kgen; ++k) {
      double sum = 0;
      for (int i = 0; i < N; ++i) {
        Eigen::MatrixXd rest(N - 1, D);
        for (int j = 0, r = 0; j < N; ++j)
          if (j != i) rest.row(r++) = X.row(j);
        const sculptor::Pca p = sculptor::pca(rest, k, centred);
        const Eigen::VectorXd y = X.row(i).transpose() - p.mean;
        const Eigen::VectorXd res = y - p.components * (p.components.transpose() * y);
        sum += std::sqrt(res.squaredNorm() / (D / 3.0));
      }
      EXPECT_NEAR(c.generalization_rmse_mm[k - 1], sum / N, 1e-8) << "centred " << centred << " k " << k;
    }
    for (int k : {1, K / 2, K}) {
      std::mt19937_64 r2(11);
      double sum = 0;
      const int S = 20000;
      for (int s = 0; s < S; ++s) {
        Eigen::VectorXd x = all.mean;
        for (int j = 0; j < k; ++j) x += n01(r2) * std::sqrt(all.variance(j)) * all.components.col(j);
        double best = 1e300;
        for (int i = 0; i < N; ++i) best = std::min(best, (x - X.row(i).transpose()).squaredNorm());
        sum += std::sqrt(best / (D / 3.0));
      }
      EXPECT_NEAR(c.specificity_rmse_mm[k - 1], sum / S, 0.02 * sum / S) << "centred " << centred << " k " << k;
    }
  }
  EXPECT_THROW(se::space_curves(X.topRows(2), true), sculptor::InvalidArgument);
}

TEST(Plot, SvgAndImageHaveTheContent) {
  se::Plot p;
  p.title = "Compactness";
  p.x_label = "components";
  p.y_label = "fraction";
  p.series.push_back({"shape", {1, 2, 3}, {0.5, 0.8, 0.9}, {0.1, 0.1, 0.05}, se::series_color(0)});
  p.series.push_back({"trait <d>", {1, 2}, {0.7, 1.0}, {}, se::series_color(1)});
  const std::string svg = se::plot_svg(p);
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find("Compactness"), std::string::npos);
  EXPECT_NE(svg.find("trait &lt;d&gt;"), std::string::npos);
  EXPECT_EQ(std::count(svg.begin(), svg.end(), '\n') > 10, true);
  const sculptor::Image im = se::plot_image(p);
  ASSERT_EQ(im.width, 640);
  int coloured = 0;  // pixels of the first series' blue
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      const auto* px = im.pixel(x, y);
      coloured += px[2] > 150 && px[0] < 80;
    }
  EXPECT_GT(coloured, 200);
  p.series[0].y[1] = std::nan("");
  EXPECT_THROW(se::plot_svg(p), sculptor::InvalidArgument);
}

// The CI-sized report: every number finite, every linked image present and non-empty.
TEST(Report, SmallReportIsComplete) {
  const sl::RegisteredDataset& d = small_data();
  sl::LearnOptions lo;
  lo.num_shape = 8;
  lo.num_trait = 5;
  const sculptor::SculptorModel m = sl::learn_model(d.subset({0, 1, 2, 3, 4, 5, 6, 7, 8, 9}), lo);
  se::EvaluationOptions eo;
  eo.num_test = 4;
  eo.face_totals = {4, 6};
  eo.render_size = 96;
  eo.num_trait_renders = 2;
  eo.curves.specificity_samples = 100;
  sculptor::test::TempDir tmp;
  const nlohmann::json r = se::evaluate_model(m, d, tmp.path(), eo);
  EXPECT_EQ(r["dataset"]["train"], 10);
  EXPECT_EQ(r["skull_fitting"]["post"]["simple_components"], 19);
  EXPECT_EQ(r["skull_fitting"]["post"]["sculptor_components"], 19);
  EXPECT_TRUE(r["face_fitting"].contains("total_6"));
  // Completion predicts the missing bone better than the model's mean bone does: the mean
  // per-vertex error against the same test scans (the last num_test of d), for both bones.
  for (const char* part : {"mandible", "maxilla"}) {
    const sculptor::ModelPart& mp = m.parts[static_cast<std::size_t>(m.find_part(part))];
    double baseline = 0;
    const int n = d.num_subjects();
    for (int i = n - eo.num_test; i < n; ++i) {
      double sum = 0;
      for (int v = 0; v < mp.num_vertices; ++v)
        sum += (d.pre.row(i).segment<3>(3 * (mp.first_vertex + v)).transpose() -
                m.v_template.row(mp.first_vertex + v).cast<double>().transpose())
                   .norm();
      baseline += sum / mp.num_vertices / eo.num_test;
    }
    const double predicted = r["completion"][part]["pre"]["mean_vertex_error_mm"]["mean"].get<double>();
    std::printf("completion of the %s (pre): %.3f mm vs the mean bone %.3f mm\n", part, predicted, baseline);
    // Measured 1.765 vs 5.063 mm (mandible), 2.591 vs 6.097 mm (maxilla): 0.35x and 0.42x.
    EXPECT_LT(predicted, 0.6 * baseline) << part;
    EXPECT_GT(r["completion"][part]["pre"]["hausdorff_mm"]["mean"].get<double>(), predicted) << part;
  }
  // The trait space means something: some leading component follows the BSSO movement.
  double best = 0;
  for (const auto& [k, v] : r["trait_correlation"].items()) best = std::max(best, std::abs(v["bsso_mm"].get<double>()));
  EXPECT_GT(best, 0.8);
  const std::string html = sculptor::read_file_bytes(tmp / "index.html");
  const std::regex src("src=\"([^\"]+)\"");
  int images = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), src); it != std::sregex_iterator(); ++it, ++images) {
    const auto path = tmp / (*it)[1].str();
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    EXPECT_GT(std::filesystem::file_size(path), 1000u) << path;
  }
  EXPECT_EQ(images, 3 + 2);  // three curve plots, two trait sheets
  for (const char* f : {"report.json", "curves_shape.csv", "curves_trait.csv", "compactness.svg"})
    EXPECT_GT(std::filesystem::file_size(tmp / f), 100u) << f;
  // report.json parses and holds no NaN/Inf (nlohmann writes them as null).
  const nlohmann::json back = nlohmann::json::parse(sculptor::read_file_bytes(tmp / "report.json"));
  EXPECT_EQ(back.dump().find("null"), std::string::npos);

  // Each experiment called on its own is its part of the report, to the bit.
  const se::DatasetSplit split = se::split_dataset(d, eo.num_test);
  ASSERT_EQ(split.train.num_subjects(), 10);
  ASSERT_EQ(split.test.num_subjects(), 4);
  EXPECT_EQ(split.test.ids.front(), d.ids[10]);
  const se::SpaceCurvesResult curves = se::space_curves_experiment(split.train, eo.curves);
  EXPECT_EQ(se::to_json(curves)["shape"], r["curves"]["shape"]);
  EXPECT_EQ(se::to_json(curves)["trait"], r["curves"]["trait"]);
  const se::AblationModels models = se::learn_ablation_models(split.train);
  const se::SkullFitting skull = se::skull_fitting(models, split.test, eo.lambda);
  EXPECT_EQ(se::to_json(skull), r["skull_fitting"]);
  // Pre and post are different scans, so different errors (a row assigned twice is not).
  EXPECT_NE(skull.pre.sculptor_mean_mm.mean, skull.post.sculptor_mean_mm.mean);
  EXPECT_NE(skull.pre.simple_mean_mm.mean, skull.post.simple_mean_mm.mean);
  const se::FaceFitting face = se::face_fitting(models.sculptor, split.test, eo.lambda, eo.face_totals);
  ASSERT_EQ(face.rows.size(), 4u);  // totals 4 and 6, pre and post
  EXPECT_EQ(face.rows[2].total, 6);
  EXPECT_EQ(face.rows[2].shape + face.rows[2].trait, 6);
  EXPECT_EQ(se::to_json(face), r["face_fitting"]);
  EXPECT_EQ(se::to_json(se::completion(models.sculptor, split.test, eo.lambda)), r["completion"]);
  const std::optional<se::TraitCorrelation> traits = se::trait_correlation(m, models.sculptor, d);
  ASSERT_TRUE(traits.has_value());
  EXPECT_TRUE(traits->planned);
  EXPECT_TRUE(traits->evaluated_model);
  EXPECT_EQ(traits->correlation.size(), 5u);
  EXPECT_EQ(se::to_json(*traits), r["trait_correlation"]);
  EXPECT_EQ(r.contains("pose_fitting"), se::pose_fitting(split.train, split.test, eo.lambda).has_value());
}
