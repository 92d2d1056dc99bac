// TriangleBvh: closest point against brute force, inside test against spheres and boxes (also
// overlapping and nested-inverted cases).
#include "sculptor/core/triangle_bvh.hpp"

#include <gtest/gtest.h>

#include <random>

#include "sculptor/core/geometry.hpp"
#include "sculptor/core/primitives.hpp"

namespace sculptor {
namespace {

TriMesh join(const TriMesh& a, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, b.F.array() + static_cast<int>(a.V.rows());
  return m;
}

}  // namespace

TEST(TriangleBvh, ClosestPointMatchesBruteForce) {
  const TriMesh s = icosphere_mesh(3, 20.0);
  const TriangleBvh bvh(s.V, s.F);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-40, 40);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    double best = std::numeric_limits<double>::infinity();
    for (int f = 0; f < s.F.rows(); ++f) {
      Eigen::Vector3d bary;
      const Eigen::Vector3d q = closest_point_on_triangle(p, s.V.row(s.F(f, 0)).transpose(),
                                                          s.V.row(s.F(f, 1)).transpose(),
                                                          s.V.row(s.F(f, 2)).transpose(), bary);
      best = std::min(best, (q - p).norm());
    }
    const TriangleBvh::Closest c = bvh.closest_point(p);
    ASSERT_GE(c.face, 0);
    EXPECT_NEAR(c.distance, best, 1e-12);
    EXPECT_NEAR((c.point - p).norm(), best, 1e-12);
    Eigen::Vector3d q = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) q += c.bary(k) * s.V.row(s.F(c.face, k)).transpose();
    EXPECT_LT((q - c.point).norm(), 1e-12);
    // A search radius below the distance finds nothing.
    EXPECT_EQ(bvh.closest_point(p, 0.5 * best).face, -1);
  }
}

// Two overlapping spheres (their union: winding number 2 in the overlap) and a box: every point
// classified as the exact solids say, away from a thin shell at the surfaces (the icosphere is a
// polyhedron inside its sphere).
TEST(TriangleBvh, InsideMatchesTheSolids) {
  const TriMesh a = icosphere_mesh(3, 10.0, Eigen::Vector3d(0, 0, 0));
  const TriMesh b = icosphere_mesh(3, 8.0, Eigen::Vector3d(9, 2, 0));
  const TriMesh box = box_mesh(Eigen::Vector3d(-30, -30, -30), Eigen::Vector3d(-20, -15, -10));
  const TriMesh all = join(join(a, b), box);
  const TriangleBvh bvh(all.V, all.F);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-35, 25);
  int inside = 0, tested = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const double da = p.norm(), db = (p - Eigen::Vector3d(9, 2, 0)).norm();
    const bool in_box = (p.array() > Eigen::Array3d(-30, -30, -30)).all() &&
                        (p.array() < Eigen::Array3d(-20, -15, -10)).all();
    const bool in_spheres = da < 10 * 0.98 || db < 8 * 0.98;
    const bool out_spheres = da > 10 && db > 8;
    if (!in_box && !in_spheres && !out_spheres) continue;  // in the polyhedra's shell
    ++tested;
    const bool truth = in_box || in_spheres;
    inside += truth;
    ASSERT_EQ(bvh.inside(p), truth) << p.transpose();
  }
  EXPECT_GT(inside, 200);
  EXPECT_GT(tested, 19000);
}

// A refitted hierarchy (the vertices moved, the triangles kept) answers as a fresh one.
TEST(TriangleBvh, RefitAnswersAsARebuild) {
  const TriMesh s = icosphere_mesh(3, 10.0);
  TriangleBvh bvh(s.V, s.F);
  Eigen::MatrixX3d moved = s.V;
  for (Eigen::Index v = 0; v < moved.rows(); ++v)
    moved.row(v) = Eigen::RowVector3d(1.5 * moved(v, 0) + 3, 0.7 * moved(v, 1), moved(v, 2) - 2);
  bvh.refit(moved);
  const TriangleBvh fresh(moved, s.F);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-20, 20);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    EXPECT_EQ(bvh.inside(p), fresh.inside(p));
    EXPECT_NEAR(bvh.closest_point(p).distance, fresh.closest_point(p).distance, 1e-12);
  }
  EXPECT_THROW(bvh.refit(moved.topRows(5)), std::exception);
}

TEST(TriangleBvh, EmptyMeshIsNeverInside) {
  const TriangleBvh bvh(Eigen::MatrixX3d(0, 3), Eigen::MatrixX3i(0, 3));
  EXPECT_FALSE(bvh.inside(Eigen::Vector3d::Zero()));
  EXPECT_EQ(bvh.closest_point(Eigen::Vector3d::Zero()).face, -1);
}

}  // namespace sculptor
