#include "sculptor/anatomy/ct_synthesis.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/primitives.hpp"

#include <Eigen/Geometry>
#include <map>

namespace sculptor {
namespace {
using namespace sculptor::anatomy;

CtSynthesisOptions small_options() {
  CtSynthesisOptions o;
  o.spacing_mm = {0.5, 0.5, 0.5};
  o.dims = {80, 80, 0};
  o.margin_mm = 4;
  return o;
}

// Soft tissue 30 mm cube with a 16 mm bone cube inside and a tooth box on it.
std::vector<CtStructure> scene() {
  return {{box_mesh({-15, -15, -15}, {15, 15, 15}), TissueLabel::SoftTissue, TissueKind::SoftTissue},
          {box_mesh({-8, -8, -8}, {8, 8, 8}), TissueLabel::Mandible, TissueKind::Bone},
          {box_mesh({-3, 8, -3}, {3, 12, 3}), TissueLabel::Teeth, TissueKind::Tooth}};
}

// Mean and standard deviation of HU over voxels whose centres lie within `radius` mm of `p`.
std::pair<double, double> stats_near(const SyntheticCt& ct, const Eigen::Vector3d& p,
                                     double radius) {
  double s = 0, s2 = 0;
  int n = 0;
  for (int k = 0; k < ct.hu.dims.z(); ++k)
    for (int j = 0; j < ct.hu.dims.y(); ++j)
      for (int i = 0; i < ct.hu.dims.x(); ++i)
        if ((ct.hu.world(i, j, k) - p).norm() <= radius) {
          const double v = ct.hu.at(i, j, k);
          s += v, s2 += v * v, ++n;
        }
  const double mean = s / n;
  return {mean, std::sqrt(std::max(0.0, s2 / n - mean * mean))};
}

TEST(CtSynthesis, TissuesHaveTheirHounsfieldValuesAndLabels) {
  const SyntheticCt ct = synthesize_ct(scene(), small_options());
  ASSERT_EQ(ct.hu.dims.x(), 80);
  // dims.z: 30 mm of scene height + 2 x 4 mm margin, at 0.5 mm, + 1.
  EXPECT_EQ(ct.hu.dims.z(), 77);
  // Spheres of ~270 voxels: the mean of N(mu, 30 HU) noise is within 8 HU at > 4 sigma.
  const auto [air, air_sd] = stats_near(ct, {0, 0, 18}, 2.0);
  const auto [soft, soft_sd] = stats_near(ct, {0, 0, 12}, 2.0);
  const auto [marrow, marrow_sd] = stats_near(ct, {0, 0, 0}, 2.0);
  // Voxel centres 0.75 mm below the bone and tooth surfaces: inside the cortex and enamel.
  const auto [cortex, cortex_sd] = stats_near(ct, {0, -7.25, 0}, 0.45);
  const auto [enamel, enamel_sd] = stats_near(ct, {0, 11.25, 0}, 0.45);
  EXPECT_NEAR(air, -1000, 8);
  EXPECT_LT(air_sd, 30);        // air noise is cut at -1024 HU, the scanner floor
  EXPECT_NEAR(soft_sd, 30, 4);  // the configured noise
  EXPECT_NEAR(soft, 40, 8);
  EXPECT_NEAR(marrow, 450, 8);
  EXPECT_GT(cortex, 1200);
  EXPECT_GT(enamel, 2300);
  const Eigen::Vector3d c = ct.labels.voxel_coords({0, 0, 0});
  EXPECT_EQ(ct.labels.at(std::lround(c.x()), std::lround(c.y()), std::lround(c.z())),
            static_cast<std::uint8_t>(TissueLabel::Mandible));
  const Eigen::Vector3d t = ct.labels.voxel_coords({0, 10, 0});
  EXPECT_EQ(ct.labels.at(std::lround(t.x()), std::lround(t.y()), std::lround(t.z())),
            static_cast<std::uint8_t>(TissueLabel::Teeth));
}

TEST(CtSynthesis, DeterministicAcrossThreadCountsAndSeedsDiffer) {
  CtSynthesisOptions o = small_options();
  o.threads = 1;
  const SyntheticCt a = synthesize_ct(scene(), o);
  o.threads = 2;
  const SyntheticCt b = synthesize_ct(scene(), o);
  EXPECT_EQ(a.hu.voxels, b.hu.voxels);
  EXPECT_EQ(a.labels.voxels, b.labels.voxels);
  o.seed = 5;
  EXPECT_NE(synthesize_ct(scene(), o).hu.voxels, a.hu.voxels);
}

TEST(InsideDepth, MatchesBruteForceWithAnisotropicSpacing) {
  VolumeU8 mask;
  mask.dims = {9, 7, 5};
  mask.spacing_mm = {0.5, 0.7, 1.3};
  mask.voxels.assign(mask.num_voxels(), 0);
  for (int k = 1; k < 4; ++k)
    for (int j = 1; j < 6; ++j)
      for (int i = 1; i < 8; ++i) mask.at(i, j, k) = (i + j) % 5 != 0;
  const VolumeF d = inside_depth_mm(mask);
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 7; ++j)
      for (int i = 0; i < 9; ++i) {
        double best = 1e300;
        for (int kk = 0; kk < 5; ++kk)
          for (int jj = 0; jj < 7; ++jj)
            for (int ii = 0; ii < 9; ++ii)
              if (!mask.at(ii, jj, kk))
                best = std::min(
                    best,
                    mask.spacing_mm.cwiseProduct(Eigen::Vector3d(i - ii, j - jj, k - kk)).norm());
        EXPECT_NEAR(d.at(i, j, k), mask.at(i, j, k) ? best : 0.0, 1e-5)
            << i << "," << j << "," << k;
      }
}

TEST(CtSynthesis, BadOptions) {
  CtSynthesisOptions o = small_options();
  o.spacing_mm.x() = 0;
  EXPECT_THROW(synthesize_ct(scene(), o), InvalidArgument);
  EXPECT_THROW(synthesize_ct({}, small_options()), InvalidArgument);
}

TEST(CtSynthesis, MetalFillingsClipAndStreakOnlyTheirSlices) {
  CtSynthesisOptions o = small_options();
  o.noise_sigma_hu = 0;
  const SyntheticCt plain = synthesize_ct(scene(), o);
  o.metal_centres_mm = {{0, 10, 0}};
  const SyntheticCt metal = synthesize_ct(scene(), o);
  const Eigen::Vector3d c = metal.hu.voxel_coords({0, 10, 0});
  EXPECT_GE(metal.hu.at(int(std::lround(c.x())), int(std::lround(c.y())), int(std::lround(c.z()))), 2500);
  // Streaks change soft tissue in the filling's slice, nothing 5 mm above or below it.
  int changed_in = 0, changed_out = 0;
  for (int k = 0; k < metal.hu.dims.z(); ++k)
    for (int j = 0; j < metal.hu.dims.y(); ++j)
      for (int i = 0; i < metal.hu.dims.x(); ++i) {
        const int d = std::abs(metal.hu.at(i, j, k) - plain.hu.at(i, j, k));
        if (d < 20) continue;
        if (std::abs(k - c.z()) * o.spacing_mm.z() < 1.6) ++changed_in;
        if (std::abs(k - c.z()) * o.spacing_mm.z() > 5.0) ++changed_out;
      }
  EXPECT_GT(changed_in, 100);
  EXPECT_EQ(changed_out, 0);
  EXPECT_EQ(metal.labels.voxels, plain.labels.voxels);  // a filling does not change labels
}

TEST(CtSynthesis, ClosedHeadClosesTheOpenFaceOutward) {
  // An open "face": a box without its back side.
  const TriMesh box = box_mesh({-40, -50, -20}, {40, 50, 20});
  TriMesh face = box;
  std::vector<int> keep;
  for (int f = 0; f < box.num_faces(); ++f) {
    bool back = true;
    for (int c = 0; c < 3; ++c) back = back && box.V(box.F(f, c), 2) < -19;
    if (!back) keep.push_back(f);
  }
  face.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t f = 0; f < keep.size(); ++f) face.F.row(static_cast<Eigen::Index>(f)) = box.F.row(keep[f]);
  const TriMesh head = closed_head(face, 50.0);
  std::map<std::pair<int, int>, int> edges;
  double volume = 0;
  for (int f = 0; f < head.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = head.F(f, c), b = head.F(f, (c + 1) % 3);
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
    volume += head.V.row(head.F(f, 0)).dot(head.V.row(head.F(f, 1)).cross(head.V.row(head.F(f, 2)))) / 6;
  }
  for (const auto& [e, n] : edges) EXPECT_EQ(n, 2);
  // Box 80 x 100 x 40 plus the dome of depth 50 over its 80 x 100 back: 8 rings, similar
  // rectangles of area A cos^2 t at depth 50 sin t (t = pi/2 m/8), stacked frustums.
  double dome = 0;
  for (int m = 0; m < 8; ++m) {
    const double t1 = M_PI / 2 * m / 8, t2 = M_PI / 2 * (m + 1) / 8;
    const double a1 = 8000 * std::pow(std::cos(t1), 2), a2 = 8000 * std::pow(std::cos(t2), 2);
    dome += 50 * (std::sin(t2) - std::sin(t1)) / 3 * (a1 + a2 + std::sqrt(a1 * a2));
  }
  EXPECT_NEAR(volume, 80.0 * 100 * 40 + dome, 1.0);
  EXPECT_NEAR(head.V.col(2).minCoeff(), -70.0, 1e-9);
}

}  // namespace
}  // namespace sculptor
