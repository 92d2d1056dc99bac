// The fold guard (flip_guard.hpp) and the rim-to-rim matches (CorrespondenceOptions).
#include <gtest/gtest.h>

#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/flip_guard.hpp"

namespace sr = sculptor::registration;
using sculptor::TriMesh;

namespace {

// A flat n x n grid in z = 0, 1 mm spacing.
TriMesh grid(int n) {
  TriMesh m;
  m.V.resize(n * n, 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) m.V.row(y * n + x) << x, y, 0.0;
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int y = 0; y + 1 < n; ++y)
    for (int x = 0; x + 1 < n; ++x) {
      const int a = y * n + x;
      m.F.row(f++) << a, a + 1, a + n + 1;
      m.F.row(f++) << a, a + n + 1, a + n;
    }
  return m;
}

}  // namespace

TEST(FlipGuard, RepairsFoldsAndLeavesTheRestAlone) {
  const TriMesh m = grid(20);
  Eigen::MatrixX3d V = m.V;
  V.rowwise() += Eigen::RowVector3d(3, -2, 1);  // a translated copy has no bad triangle
  EXPECT_EQ(sr::count_bad_triangles(V, m.V, m.F), 0);
  // Fold: one vertex pushed across two of its neighbours, another collapsed onto its neighbour.
  V.row(5 * 20 + 5) += Eigen::RowVector3d(2.5, 0.3, 0.0);
  V.row(14 * 20 + 12) = V.row(14 * 20 + 13);
  const sculptor::TriangleQuality before = sculptor::triangle_quality(V, m.V, m.F);
  EXPECT_GT(before.flipped, 0);
  const int bad = sr::count_bad_triangles(V, m.V, m.F);
  EXPECT_GT(bad, before.flipped);  // near-flips and the collapsed ones count too
  const Eigen::MatrixX3d V_in = V;
  const sr::FlipRepairReport r = sr::repair_flips(V, m.V, m.F);
  EXPECT_EQ(r.bad_before, bad);
  EXPECT_EQ(r.bad_after, 0);
  EXPECT_EQ(sr::count_bad_triangles(V, m.V, m.F), 0);
  const sculptor::TriangleQuality after = sculptor::triangle_quality(V, m.V, m.F);
  EXPECT_EQ(after.flipped, 0);
  EXPECT_EQ(after.degenerate, 0);
  // Local: the far corner did not move, and fewer than a quarter of the vertices did.
  EXPECT_EQ((V.row(19 * 20 + 0) - V_in.row(19 * 20 + 0)).norm(), 0.0);
  EXPECT_LT(r.vertices_moved, 100);
  EXPECT_TRUE(V.allFinite());
  Eigen::MatrixX3d short_v = V.topRows(10);
  EXPECT_THROW(sr::repair_flips(short_v, m.V, m.F), sculptor::InvalidArgument);
}

TEST(RimMatches, TemplateRimVerticesFindTheScanRim) {
  const TriMesh scan = grid(11);
  TriMesh templ = grid(11);
  templ.V.col(0) *= 0.9;  // the template is narrower: its rim lies inside the scan's
  templ.V.col(1) *= 0.9;
  const sculptor::SurfaceIndex index(scan);
  const std::vector<int> none;
  sr::CorrespondenceOptions o;
  o.target_to_template = false;
  const sr::Correspondences plain = sr::find_correspondences(templ.V, templ.F, index, none, o);
  o.match_boundaries = true;
  const sr::Correspondences rim = sr::find_correspondences(templ.V, templ.F, index, none, o);
  ASSERT_EQ(rim.vertex.size(), plain.vertex.size() + 40u);  // 40 rim vertices of an 11 x 11 grid
  for (size_t m = plain.vertex.size(); m < rim.vertex.size(); ++m) {
    const Eigen::Vector3d q = rim.target_point[m];
    const bool on_rim = std::abs(q.x()) < 1e-9 || std::abs(q.x() - 10) < 1e-9 ||
                        std::abs(q.y()) < 1e-9 || std::abs(q.y() - 10) < 1e-9;
    EXPECT_TRUE(on_rim) << q.transpose();
    EXPECT_EQ(rim.target_normal[m].squaredNorm(), 0.0);  // point-to-point only
  }
}
