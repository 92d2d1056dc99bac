#include "sculptor/learning/population_model.hpp"

#include <gtest/gtest.h>

#include "sculptor/core/error.hpp"
#include "sculptor/model/evaluate.hpp"

namespace sculptor::learning {
namespace {

TEST(Pca, RecoversKnownComponentsAndVariances) {
  // Samples along two orthogonal directions with standard deviations 3 and 1, plus an offset.
  const int N = 400, D = 5;
  Eigen::VectorXd u(D), w(D), offset(D);
  u << 1, 1, 0, 0, 0;
  w << 0, 0, 1, -1, 0;
  u.normalize();
  w.normalize();
  offset << 10, -2, 3, 0, 1;
  Eigen::MatrixXd X(N, D);
  for (int i = 0; i < N; ++i) {
    const double a = 3.0 * std::sin(0.37 * i) * std::sqrt(2.0),
                 b = std::cos(1.13 * i) * std::sqrt(2.0);
    X.row(i) = (offset + a * u + b * w).transpose();
  }
  const Pca p = pca(X, 2, true);
  EXPECT_NEAR(std::abs(p.components.col(0).dot(u)), 1.0, 1e-3);
  EXPECT_NEAR(std::abs(p.components.col(1).dot(w)), 1.0, 1e-3);
  EXPECT_NEAR(p.variance(0), 9.0, 0.3);
  EXPECT_NEAR(p.variance(1), 1.0, 0.05);
  EXPECT_NEAR((p.mean - X.colwise().mean().transpose()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((p.components.transpose() * p.components - Eigen::Matrix2d::Identity()).norm(), 0.0,
              1e-9);
  EXPECT_THROW(pca(X.topRows(3), 3, true), InvalidArgument);
}

TEST(PopulationModel, SmallModelIsValidAndItsTraitMovesTheMandible) {
  PopulationModelOptions o;
  o.num_subjects = 8;
  o.num_shape = 4;
  o.num_trait = 3;
  o.resolution = anatomy::AnatomyResolution::coarse();
  const SculptorModel m = build_population_model(o);
  EXPECT_EQ(m.num_shape(), 4);
  EXPECT_EQ(m.num_trait(), 3);
  // 8 subjects at a quarter jaw-open: W and P are learned when any jaw-open scan is drawn.
  EXPECT_EQ(m.posedirs_learned, m.provenance.find("jaw-open scans") != std::string::npos);
  ASSERT_EQ(m.parts.size(), 3u);
  EXPECT_EQ(m.parts[0].name, "mandible");
  ASSERT_NE(m.find_landmarks("skeletal"), nullptr);
  EXPECT_EQ(m.find_landmarks("skeletal")->names.size(), 29u);
  EXPECT_EQ(m.find_landmarks("ibug68")->names.size(), 68u);
  // Mandible follows the jaw, maxilla the root.
  EXPECT_EQ(m.lbs_weights(0, kJawJoint), 1.0f);
  EXPECT_EQ(m.lbs_weights(m.parts[1].first_vertex, kRootJoint), 1.0f);
  // The first trait component (the largest surgery offset) moves bone: some vertex by > 1 mm.
  ModelParams p;
  p.trait = Eigen::VectorXf::Unit(3, 0) * 2.0f;
  const VerticesF v = evaluate(m, p);
  EXPECT_GT((v - m.v_template).rowwise().norm().maxCoeff(), 1.0f);
  // Shape components are scaled to one standard deviation, so +-1 stays within ~20 mm.
  ModelParams q;
  q.shape = Eigen::VectorXf::Ones(4);
  EXPECT_LT((evaluate(m, q) - m.v_template).rowwise().norm().maxCoeff(), 40.0f);
}

TEST(PopulationModel, OptionsAreValidated) {
  PopulationModelOptions o;
  o.num_subjects = 10;
  o.num_shape = 10;  // needs <= subjects - 1
  EXPECT_THROW(build_population_model(o), InvalidArgument);
}

}  // namespace
}  // namespace sculptor::learning
