// Exactness of the validation distances (docs/ct-validation.md: an earlier version tested only
// the triangles around the nearest vertices and overstated distances to coarse meshes).
#include <gtest/gtest.h>

#include "sculptor/volume/validate.hpp"

namespace {

using namespace sculptor;

TEST(Validate, PointToMeshIsExactNextToLargeTriangles) {
  // One large triangle in z = 0 and, 4 mm above it, a fine grid patch of 20 x 20 vertices: the
  // nearest vertices of a point 1 mm above the large triangle are all in the patch.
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
  Eigen::MatrixX3d p(3, 3);
  p << 0, 0, 1,     // 1 mm above the large triangle, under the patch (4 mm away)
      0, 0, 4.5,    // between: the patch is nearer (0.5 mm)
      50, -90, -2;  // below the large triangle, far from the patch
  const std::vector<double> d = volume::point_to_mesh_distances(p, m);
  EXPECT_NEAR(d[0], 1.0, 1e-12);
  EXPECT_NEAR(d[1], 0.5, 1e-12);
  EXPECT_NEAR(d[2], 2.0, 1e-12);
  EXPECT_NEAR(volume::distance_stats(d).mean, 3.5 / 3, 1e-12);
}

}  // namespace
