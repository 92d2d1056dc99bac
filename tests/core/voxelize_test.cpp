#include "sculptor/core/voxelize.hpp"

#include <gtest/gtest.h>

#include "sculptor/core/error.hpp"
#include "sculptor/core/primitives.hpp"

namespace sculptor {
namespace {

VolumeF grid(const Eigen::Vector3i& dims, double spacing, const Eigen::Vector3d& origin,
             const Eigen::Matrix3d& direction = Eigen::Matrix3d::Identity()) {
  VolumeF g;
  g.dims = dims;
  g.spacing_mm = Eigen::Vector3d::Constant(spacing);
  g.origin_mm = origin;
  g.direction = direction;
  return g;
}

double total(const VolumeF& v) {
  double s = 0;
  for (float x : v.voxels) s += x;
  return s * v.spacing_mm.prod();
}

TEST(Voxelize, BoxVolumeAndInteriorAreExact) {
  const TriMesh m = box_mesh({-3.3, -2.2, -1.7}, {4.1, 3.6, 2.9});
  const VolumeF g = grid({24, 20, 16}, 0.5, {-5, -4, -3});
  const VolumeF c = voxel_coverage(m, g, {.samples = 4});
  const double expected = 7.4 * 5.8 * 4.6;
  // Across the rays the box faces are resolved to 1/(2*4) voxel: 1 % of this box's volume.
  EXPECT_NEAR(total(c), expected, 0.01 * expected);
  EXPECT_FLOAT_EQ(c.at(10, 8, 6), 1.0f);  // (0, 0, 0) mm, deep inside
  EXPECT_FLOAT_EQ(c.at(0, 0, 0), 0.0f);
  // Along the ray axis (j) a partial voxel is exact: y = 3.6 cuts voxel j = 15 (3.25..3.75).
  EXPECT_NEAR(c.at(10, 15, 6), 0.7f, 1e-5f);
}

TEST(Voxelize, NestedReversedComponentSubtracts) {
  TriMesh outer = box_mesh({-4, -4, -4}, {4, 4, 4});
  const TriMesh inner = box_mesh({-2, -2, -2}, {2, 2, 2});
  TriMesh hollow = outer;
  hollow.V.conservativeResize(16, 3);
  hollow.V.bottomRows(8) = inner.V;
  hollow.F.conservativeResize(24, 3);
  hollow.F.bottomRows(12) = inner.F.array() + 8;
  const VolumeF g = grid({20, 20, 20}, 0.5, {-4.75, -4.75, -4.75});
  const VolumeF c = voxel_coverage(hollow, g);
  EXPECT_NEAR(total(c), 512.0 - 64.0, 0.02 * 448.0);
  EXPECT_FLOAT_EQ(c.at(10, 10, 10), 0.0f);  // inside the cavity
}

TEST(Voxelize, RotatedGridGivesTheSameVolumeAndThreadsDoNotMatter) {
  const TriMesh m = box_mesh({-3, -2, -1}, {3, 2, 1});
  const VolumeF g = grid({40, 40, 40}, 0.3, {-5.85, -5.85, 5.85}, axial_direction());
  const VolumeF one = voxel_coverage(m, g, {.samples = 3, .threads = 1});
  const VolumeF two = voxel_coverage(m, g, {.samples = 3, .threads = 2});
  EXPECT_EQ(one.voxels, two.voxels);
  EXPECT_NEAR(total(one), 48.0, 0.02 * 48.0);
}

TEST(Voxelize, BadInput) {
  TriMesh m = box_mesh({0, 0, 0}, {1, 1, 1});
  EXPECT_THROW(voxel_coverage(m, VolumeF{}), InvalidArgument);
  m.F(0, 0) = 99;
  EXPECT_THROW(voxel_coverage(m, grid({4, 4, 4}, 1, {0, 0, 0})), InvalidArgument);
  EXPECT_THROW(
      voxel_coverage(box_mesh({0, 0, 0}, {1, 1, 1}), grid({4, 4, 4}, 1, {0, 0, 0}), {.samples = 0}),
      InvalidArgument);
}

}  // namespace
}  // namespace sculptor
