// count_self_intersections: two crossing triangles, a closed icosphere, a vertex pushed through.
#include "sculptor/core/self_intersection.hpp"

#include <gtest/gtest.h>

#include "sculptor/core/primitives.hpp"

namespace sculptor {

TEST(SelfIntersection, TwoCrossingTriangles) {
  TriMesh m;
  m.V.resize(6, 3);
  m.V << 0, 0, 0, 2, 0, 0, 0, 2, 0,  //
      0.5, 0.5, -1, 0.5, 0.5, 1, 1.5, 1.5, 0.2;
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 3, 4, 5;
  EXPECT_EQ(count_self_intersections(m), 1);
  // Moved apart along x: no contact.
  m.V.col(0).tail(3).array() += 5.0;
  EXPECT_EQ(count_self_intersections(m), 0);
}

TEST(SelfIntersection, CoplanarOverlapAndSeparation) {
  const Eigen::Vector3d a(0, 0, 0), b(2, 0, 0), c(0, 2, 0);
  EXPECT_TRUE(triangles_intersect(a, b, c, {0.5, 0.5, 0}, {3, 0.5, 0}, {0.5, 3, 0}));
  EXPECT_FALSE(triangles_intersect(a, b, c, {5, 5, 0}, {6, 5, 0}, {5, 6, 0}));
  // Parallel planes 1 mm apart.
  EXPECT_FALSE(triangles_intersect(a, b, c, {0, 0, 1}, {2, 0, 1}, {0, 2, 1}));
}

TEST(SelfIntersection, ClosedIcosphereHasNone) {
  const TriMesh s = icosphere_mesh(4, 20.0);
  EXPECT_EQ(count_self_intersections(s), 0);
}

TEST(SelfIntersection, VertexPushedThroughMakesAFold) {
  TriMesh s = icosphere_mesh(3, 20.0);
  // Push vertex 0 through the sphere and out of its far side: its fan now crosses the far
  // side's triangles (pushed only to the inside, the fan is a dent that crosses nothing).
  s.V.row(0) *= -1.3;
  EXPECT_GT(count_self_intersections(s), 0);
  const auto pairs = self_intersecting_pairs(s, 3);
  EXPECT_EQ(pairs.size(), 3u);
  for (const auto& [i, j] : pairs) EXPECT_LT(i, j);
}

}  // namespace sculptor
