// Surface distances and the closest-point index: exact next to large triangles (an earlier
// version tested only the triangles around the nearest vertices and overstated distances to
// coarse meshes, docs/ct-validation.md), the summary statistics, the symmetric distance and the
// point-set Chamfer / Hausdorff distances of known configurations.
#include "sculptor/core/surface_distance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/primitives.hpp"
#include "sculptor/core/surface_index.hpp"

namespace sculptor {
namespace {

// One large triangle in z = 0 and, 5 mm above it, a fine grid patch of 20 x 20 vertices: the
// nearest vertices of a point 1 mm above the large triangle are all in the patch.
TriMesh large_triangle_under_a_patch() {
  TriMesh m;
  const int n = 20;
  m.V.resize(3 + n * n, 3);
  m.V.row(0) << -100, -100, 0;
  m.V.row(1) << 100, -100, 0;
  m.V.row(2) << 0, 100, 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) m.V.row(3 + j * n + i) << -1 + 0.1 * i, -1 + 0.1 * j, 5.0;
  std::vector<Eigen::Vector3i> f{{0, 1, 2}};
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const int a = 3 + j * n + i;
      f.push_back({a, a + 1, a + n});
      f.push_back({a + 1, a + n + 1, a + n});
    }
  m.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t t = 0; t < f.size(); ++t) m.F.row(static_cast<Eigen::Index>(t)) = f[t];
  return m;
}

Eigen::MatrixX3d probes() {
  Eigen::MatrixX3d p(3, 3);
  p << 0, 0, 1,     // 1 mm above the large triangle, under the patch (4 mm away)
      0, 0, 4.5,    // between: the patch is nearer (0.5 mm)
      50, -90, -2;  // below the large triangle, far from the patch
  return p;
}

}  // namespace

TEST(SurfaceDistance, ExactNextToLargeTriangles) {
  const Eigen::VectorXd d = surface_distances(probes(), large_triangle_under_a_patch());
  ASSERT_EQ(d.size(), 3);
  EXPECT_NEAR(d(0), 1.0, 1e-12);
  EXPECT_NEAR(d(1), 0.5, 1e-12);
  EXPECT_NEAR(d(2), 2.0, 1e-12);
  EXPECT_NEAR(distance_stats(d).mean_mm, 3.5 / 3, 1e-12);
  // The same with one thread.
  EXPECT_EQ(surface_distances(probes(), large_triangle_under_a_patch(), 1), d);
  EXPECT_THROW(surface_distances(probes(), TriMesh{}), InvalidArgument);
}

TEST(SurfaceIndex, ClosestPointIsExactNextToLargeTriangles) {
  const TriMesh m = large_triangle_under_a_patch();
  const SurfaceIndex index(m);
  const Eigen::MatrixX3d p = probes();
  const double expected[3] = {1.0, 0.5, 2.0};
  for (int i = 0; i < 3; ++i) {
    const SurfacePoint sp = index.closest_point(p.row(i).transpose());
    EXPECT_NEAR(sp.distance, expected[i], 1e-12) << i;
    EXPECT_NEAR((sp.point - p.row(i).transpose()).norm(), expected[i], 1e-12) << i;
    EXPECT_NEAR(std::abs(sp.normal.z()), 1.0, 1e-12) << i;  // both sheets lie in z planes
  }
  // Under the patch, on the large triangle's interior: not on a rim although its corners are.
  EXPECT_EQ(index.closest_point(p.row(0).transpose()).face, 0);
  EXPECT_FALSE(index.closest_point(p.row(0).transpose()).on_boundary);
  // Beside the patch's edge, level with it: on the patch's rim.
  EXPECT_TRUE(index.closest_point(Eigen::Vector3d(2.0, 0.0, 5.0)).on_boundary);
  double d2 = 0;
  EXPECT_EQ(index.nearest_vertex(Eigen::Vector3d(-1.02, -0.99, 5.0), &d2), 3);
  EXPECT_NEAR(d2, 0.02 * 0.02 + 0.01 * 0.01, 1e-12);
}

TEST(SurfaceDistance, StatsOfKnownSets) {
  Eigen::VectorXd d(5);
  d << 4, 0, 3, 1, 2;
  const DistanceStats s = distance_stats(d);
  EXPECT_EQ(s.count, 5);
  EXPECT_DOUBLE_EQ(s.mean_mm, 2.0);
  EXPECT_DOUBLE_EQ(s.rms_mm, std::sqrt(6.0));
  EXPECT_DOUBLE_EQ(s.median_mm, 2.0);
  EXPECT_DOUBLE_EQ(s.p95_mm, 4.0);
  EXPECT_DOUBLE_EQ(s.max_mm, 4.0);
  EXPECT_EQ(distance_stats(Eigen::VectorXd(0)).count, 0);
  d(1) = NAN;
  EXPECT_THROW(distance_stats(d), InvalidArgument);
  EXPECT_THROW(pointwise_distances(Eigen::MatrixX3d(2, 3), Eigen::MatrixX3d(3, 3)),
               InvalidArgument);
}

TEST(SurfaceDistance, SymmetricAndPointSetDistancesOfConcentricSpheres) {
  // Radius 10 and 12 with the same vertex directions: every nearest neighbour is the
  // corresponding vertex, 2 mm away.
  const TriMesh sphere = icosphere_mesh(3, 1.0, Eigen::Vector3d::Zero());
  const ChamferHausdorff ch = chamfer_hausdorff(10 * sphere.V, 12 * sphere.V);
  EXPECT_NEAR(ch.chamfer_mm, 2.0, 1e-9);
  EXPECT_NEAR(ch.hausdorff_mm, 2.0, 1e-9);
  EXPECT_THROW(chamfer_hausdorff(Eigen::MatrixX3d(0, 3), sphere.V), InvalidArgument);
  // To the surfaces: the outer vertices are 2 mm from the inner sphere's vertices and no nearer
  // to its facets (inside radius 10); the inner vertices are nearer than 2 mm to the outer
  // facets, and farther than 2 mm less the outer polyhedron's sag.
  TriMesh inner = sphere, outer = sphere;
  inner.V *= 10;
  outer.V *= 12;
  const Eigen::VectorXd out_in = surface_distances(outer.V, inner);
  EXPECT_NEAR(out_in.minCoeff(), 2.0, 1e-9);
  EXPECT_NEAR(out_in.maxCoeff(), 2.0, 1e-9);
  const Eigen::VectorXd in_out = surface_distances(inner.V, outer);
  EXPECT_LT(in_out.maxCoeff(), 2.0);
  EXPECT_GT(in_out.minCoeff(), 1.7);
  const DistanceStats s = symmetric_surface_distance(inner, outer);
  EXPECT_EQ(s.count, 2 * sphere.num_vertices());
  EXPECT_NEAR(s.mean_mm, 0.5 * (out_in.mean() + in_out.mean()), 1e-12);
  EXPECT_NEAR(s.max_mm, 2.0, 1e-9);
}

}  // namespace sculptor
