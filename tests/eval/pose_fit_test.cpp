// Fitting with pose (model/fit.hpp, PoseFitter) on the virtual LUCY's jaw-open scans: held-out
// subjects, a model learned (T, S, D and W, P) from the others, only the face observed.
#include <gtest/gtest.h>

#include <cmath>

#include "sculptor/eval/metrics.hpp"
#include "sculptor/learning/learn.hpp"
#include "sculptor/model/fit.hpp"

namespace se = sculptor::eval;
namespace sl = sculptor::learning;

TEST(PoseFitLucy, JawOpenScansFitFarBetterWithPose) {
  sl::SyntheticDatasetOptions o;
  o.num_subjects = 18;
  o.seed = 5;
  o.resolution = sculptor::anatomy::AnatomyResolution::coarse();
  o.jaw_open_fraction = 0.5;
  o.expression_fraction = 0;
  o.nonneutral_fraction = 0;  // neutral pre/post scans: the comparison is pose vs no pose
  const sl::RegisteredDataset d = sl::synthetic_dataset(o);
  const int n_train = 13;
  std::vector<int> rows;
  for (int i = 0; i < n_train; ++i) rows.push_back(i);
  sl::LearnOptions lo;
  lo.num_shape = lo.num_trait = -1;  // all: 12 shape + 13 trait
  const sculptor::SculptorModel m = sl::learn_model(d.subset(rows), lo);
  ASSERT_TRUE(m.posedirs_learned);

  sculptor::FitOptions fo;
  fo.parts = {"face"};  // lambda 0.08 (paper)
  const sculptor::LinearFitter closed(m, fo);
  const sculptor::PoseFitter posed(m, fo);
  const sculptor::ModelPart& face = m.parts[static_cast<std::size_t>(m.find_part("face"))];
  const sculptor::ModelPart& mand = m.parts[static_cast<std::size_t>(m.find_part("mandible"))];
  auto part = [](const Eigen::VectorXd& x, const sculptor::ModelPart& p) {
    return Eigen::VectorXd(x.segment(3 * p.first_vertex, 3 * p.num_vertices));
  };
  double face0 = 0, face1 = 0, mand0 = 0, mand1 = 0, worst_angle = 0;
  int n = 0;
  for (const sl::PosedScan& s : d.posed) {
    if (s.subject < n_train) continue;
    const Eigen::VectorXd a = closed.fit(s.vertices).vertices;
    const sculptor::PoseFitResult b = posed.fit(s.vertices);
    const double f0 =
        sculptor::distance_stats(se::vertex_distances(part(a, face), part(s.vertices, face))).rms_mm;
    const double f1 =
        sculptor::distance_stats(se::vertex_distances(part(b.vertices, face), part(s.vertices, face)))
            .rms_mm;
    const double m0 =
        sculptor::distance_stats(se::vertex_distances(part(a, mand), part(s.vertices, mand))).mean_mm;
    const double m1 =
        sculptor::distance_stats(se::vertex_distances(part(b.vertices, mand), part(s.vertices, mand)))
            .mean_mm;
    const double angle = b.jaw_rot.norm() * 180.0 / 3.14159265358979323846;
    const double truth = s.truth.at("opening_deg").get<double>();
    std::printf(
        "subject %d, opening %.2f deg: fitted %.2f deg in %d steps; face RMSE %.3f -> %.3f mm, "
        "mandible (predicted) %.3f -> %.3f mm\n",
        s.subject, truth, angle, b.iterations, f0, f1, m0, m1);
    face0 += f0, face1 += f1, mand0 += m0, mand1 += m1;
    worst_angle = std::max(worst_angle, std::abs(angle - std::abs(truth)));
    ++n;
  }
  ASSERT_GE(n, 2) << "too few held-out jaw-open scans";
  std::printf(
      "%d scans: mean face RMSE %.3f (theta = 0) vs %.3f mm (with pose), mandible %.3f vs "
      "%.3f mm, worst opening error %.2f deg\n",
      n, face0 / n, face1 / n, mand0 / n, mand1 / n, worst_angle);
  // Measured (2 held-out scans, 24.8 and 21.3 deg open): face RMSE 15.60 -> 1.09 mm, predicted
  // mandible 21.12 -> 2.94 mm, opening within 0.08 deg.
  EXPECT_LT(face1, 0.2 * face0);
  EXPECT_LT(mand1, 0.3 * mand0);
  EXPECT_LT(worst_angle, 1.0);
}
