// repair_mesh / inspect_mesh / guess_unit_scale (core/mesh_repair.hpp) on synthetic defects cut
// into icospheres and boxes whose repaired form is known exactly.
#include "sculptor/core/mesh_repair.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/primitives.hpp"

namespace {

using namespace sculptor;

TriMesh concat(const TriMesh& a, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + static_cast<int>(a.V.rows())).matrix();
  return m;
}

double signed_volume(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F) {
  double six_v = 0;
  for (int f = 0; f < F.rows(); ++f)
    six_v += V.row(F(f, 0)).dot(V.row(F(f, 1)).cross(V.row(F(f, 2))));
  return six_v / 6;
}

int boundary_vertices(const TriMesh& m) {
  int n = 0;
  for (bool b : boundary_vertex_mask(m.F, m.num_vertices())) n += b ? 1 : 0;
  return n;
}

void expect_closed_manifold(const TriMesh& m) {
  EXPECT_EQ(count_nonmanifold_edges(m.F), 0);
  EXPECT_EQ(boundary_vertices(m), 0);
  EXPECT_GE(m.F.minCoeff(), 0);
  EXPECT_LT(m.F.maxCoeff(), m.num_vertices());
}

// One vertex per triangle corner (an STL-like soup), each moved by up to 1e-7 mm.
TriMesh triangle_soup(const TriMesh& m) {
  TriMesh soup;
  soup.V.resize(3 * m.F.rows(), 3);
  soup.F.resize(m.F.rows(), 3);
  for (int f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int c = 3 * f + k;
      soup.V.row(c) = m.V.row(m.F(f, k)) + 1e-7 * Eigen::RowVector3d(std::sin(c), std::cos(c), 0);
      soup.F(f, k) = c;
    }
  return soup;
}

TEST(MeshRepair, WeldsATriangleSoupBackIntoTheSphere) {
  const TriMesh sphere = icosphere_mesh(2, 10.0);
  TriMesh soup = triangle_soup(sphere);
  soup.vertex_scalars["x"] = soup.V.col(0);
  soup.colors.resize(soup.V.rows(), 3);
  for (int v = 0; v < soup.V.rows(); ++v) {
    for (int d = 0; d < 3; ++d) {
      soup.colors(v, d) = static_cast<std::uint8_t>(std::lround(100 + 10 * soup.V(v, d)));
    }
  }
  soup.UV.resize(soup.V.rows(), 2);  // per corner: row c of UV for corner c
  soup.UV.col(0) = soup.V.col(0);
  soup.UV.col(1) = soup.V.col(1);
  soup.F_uv = soup.F;
  const Eigen::MatrixX3i F_uv_before = soup.F_uv;

  const MeshRepairReport r = repair_mesh(soup);
  std::printf("soup: %s; %d -> %d vertices\n", r.summary().c_str(), 3 * sphere.num_faces(),
              soup.num_vertices());
  EXPECT_EQ(r.vertices_merged, 3 * sphere.num_faces() - sphere.num_vertices());
  EXPECT_EQ(soup.num_vertices(), sphere.num_vertices());
  EXPECT_EQ(soup.num_faces(), sphere.num_faces());
  expect_closed_manifold(soup);
  EXPECT_EQ(r.faces_reoriented, 0);
  EXPECT_NEAR(signed_volume(soup.V, soup.F), signed_volume(sphere.V, sphere.F), 1e-4);
  // Every kept vertex keeps its own attributes (the welded-away ones are dropped).
  ASSERT_EQ(soup.vertex_scalars["x"].size(), soup.V.rows());
  ASSERT_EQ(soup.colors.rows(), soup.V.rows());
  for (int v = 0; v < soup.V.rows(); ++v) {
    EXPECT_EQ(soup.vertex_scalars["x"](v), soup.V(v, 0));
    EXPECT_EQ(soup.colors(v, 1), static_cast<std::uint8_t>(std::lround(100 + 10 * soup.V(v, 1))));
  }
  EXPECT_EQ(soup.F_uv, F_uv_before);  // corner indices untouched: no triangle removed
}

TEST(MeshRepair, RemovesDuplicateAndDegenerateTrianglesAndFixesGroups) {
  const TriMesh box = box_mesh({0, 0, 0}, {10, 20, 30});
  TriMesh m = box;
  m.V.conservativeResize(11, 3);
  m.V.row(8) << 50, 0, 0;  // three collinear vertices: a zero-area triangle of its own
  m.V.row(9) << 60, 0, 0;
  m.V.row(10) << 70, 0, 0;
  m.F.conservativeResize(15, 3);
  m.F.row(12) << box.F(3, 0), box.F(3, 2), box.F(3, 1);  // face 3 again, other winding
  m.F.row(13) << 0, 0, 1;                                // repeated index
  m.F.row(14) << 8, 9, 10;
  m.groups = {{"front", 0, 6}, {"back", 6, 9}};
  const MeshRepairReport r = repair_mesh(m);
  std::printf("duplicates: %s\n", r.summary().c_str());
  EXPECT_EQ(r.degenerate_removed, 2);
  EXPECT_EQ(r.duplicate_faces_removed, 1);
  EXPECT_EQ(r.vertices_merged, 0);
  EXPECT_EQ(m.V, box.V);  // the collinear triangle's vertices are gone with it
  EXPECT_EQ(m.F, box.F);
  ASSERT_EQ(m.groups.size(), 2u);
  EXPECT_EQ(m.groups[1].first_face, 6);
  EXPECT_EQ(m.groups[1].face_count, 6);
  EXPECT_NE(r.summary().find("removed 1 duplicate triangle"), std::string::npos) << r.summary();
}

// A triangle hanging off edge (a, b) of a sphere: three triangles on one edge, and with
// flap_triangles = 2 a second triangle beside it, joined to it across a manifold edge.
// vertex_scalars["id"] numbers the input vertices.
TriMesh sphere_with_fin(const TriMesh& sphere, int flap_triangles = 1) {
  TriMesh m = sphere;
  const int a = sphere.F(0, 0), b = sphere.F(0, 1), nv = static_cast<int>(sphere.V.rows());
  m.V.conservativeResize(nv + flap_triangles, 3);
  m.V.row(nv) = 1.05 * 0.5 * (sphere.V.row(a) + sphere.V.row(b));  // 0.5 mm off the surface
  m.F.conservativeResize(m.F.rows() + flap_triangles, 3);
  m.F.row(sphere.F.rows()) << a, b, nv;
  if (flap_triangles == 2) {
    m.V.row(nv + 1) = 1.05 * sphere.V.row(b);
    m.F.row(sphere.F.rows() + 1) << nv, b, nv + 1;
  }
  m.vertex_scalars["id"] = Eigen::VectorXd::LinSpaced(m.V.rows(), 0, m.V.rows() - 1.0);
  return m;
}

// A one-triangle fin is a dangling flap and dropped; a two-triangle flap is split off at the
// edge and removed as debris. Either way the sphere comes back exactly.
TEST(MeshRepair, RemovesAFinOrAFlapOnANonManifoldEdge) {
  const TriMesh sphere = icosphere_mesh(3, 10.0);
  for (int flap_triangles : {1, 2}) {
    SCOPED_TRACE(flap_triangles);
    TriMesh m = sphere_with_fin(sphere, flap_triangles);
    ASSERT_EQ(count_nonmanifold_edges(m.F), 1);
    const MeshRepairReport r = repair_mesh(m);
    std::printf("%d-triangle flap: %s\n", flap_triangles, r.summary().c_str());
    EXPECT_EQ(r.nonmanifold_edges, 1);
    EXPECT_EQ(r.nonmanifold_fixed, 1);
    EXPECT_EQ(r.nonmanifold_faces_dropped, flap_triangles == 1 ? 1 : 0);
    EXPECT_EQ(r.pieces_removed, flap_triangles == 1 ? 0 : 1);
    EXPECT_EQ(r.faces_removed_as_debris, flap_triangles == 1 ? 0 : 2);
    EXPECT_EQ(r.boundary_loops_left, 0);
    EXPECT_EQ(m.V, sphere.V);  // the flap's own vertices went with it
    EXPECT_EQ(m.F, sphere.F);
    expect_closed_manifold(m);
  }
  TriMesh fin = sphere_with_fin(sphere);
  EXPECT_EQ(repair_mesh(fin).summary(),
            "fixed 1 non-manifold edge, dropped 1 triangle on non-manifold edges");
}

TEST(MeshRepair, KeepsASplitFlapWithoutDebrisRemovalAndCopiesItsAttributes) {
  const TriMesh sphere = icosphere_mesh(3, 10.0);
  const TriMesh input = sphere_with_fin(sphere, 2);
  TriMesh m = input;
  MeshRepairOptions o;
  o.debris_area_fraction = 0;
  const MeshRepairReport r = repair_mesh(m, o);
  std::printf("flap kept: %s; %d -> %d vertices\n", r.summary().c_str(), input.num_vertices(),
              m.num_vertices());
  EXPECT_EQ(count_nonmanifold_edges(m.F), 0);
  EXPECT_EQ(m.num_faces(), input.num_faces());
  EXPECT_EQ(m.num_vertices(), input.num_vertices() + 2);  // the flap's own a and b
  EXPECT_EQ(r.boundary_loops_left, 1);  // the flap's rim: it bounds the whole flap
  EXPECT_EQ(r.holes_filled, 0);
  const Eigen::VectorXd& id = m.vertex_scalars.at("id");
  ASSERT_EQ(id.size(), m.V.rows());
  for (int v = 0; v < m.V.rows(); ++v) {
    EXPECT_EQ(m.V.row(v), input.V.row(static_cast<int>(id(v)))) << v;
  }
}

TEST(MeshRepair, FillsASmallHoleAndLeavesALargeOneOpen) {
  const TriMesh sphere = icosphere_mesh(3, 10.0);  // edges about 1.2 mm
  std::vector<int> keep, cap;
  for (int f = 0; f < sphere.F.rows(); ++f) {
    const bool at_vertex_0 = (sphere.F.row(f).array() == 0).any();  // a valence-5 vertex
    if (!at_vertex_0) keep.push_back(f);
    if (sphere.V(sphere.F(f, 0), 2) < 7 || sphere.V(sphere.F(f, 1), 2) < 7 ||
        sphere.V(sphere.F(f, 2), 2) < 7) {
      cap.push_back(f);
    }
  }
  TriMesh holed = submesh(sphere, keep);
  ASSERT_EQ(boundary_vertices(holed), 5);
  const MeshRepairReport r = repair_mesh(holed);
  std::printf("small hole: %s; volume %.3f vs %.3f mm^3\n", r.summary().c_str(),
              signed_volume(holed.V, holed.F), signed_volume(sphere.V, sphere.F));
  EXPECT_EQ(r.holes_filled, 1);
  EXPECT_EQ(r.boundary_loops_left, 0);
  EXPECT_EQ(holed.num_faces(), sphere.num_faces() - 5 + 3);
  expect_closed_manifold(holed);
  // The pentagon's cap (vertex 0 sits ~0.1 mm above it) is a sliver of the 4 189 mm^3 ball.
  EXPECT_NEAR(signed_volume(holed.V, holed.F), signed_volume(sphere.V, sphere.F), 1.0);

  TriMesh open = submesh(sphere, cap);  // the rim at z = 7 mm is ~14 mm across
  const TriMesh before = open;
  const MeshRepairReport rim = repair_mesh(open);
  std::printf("large hole: %s\n", rim.summary().c_str());
  EXPECT_EQ(rim.holes_filled, 0);
  EXPECT_EQ(rim.boundary_loops_left, 1);
  EXPECT_FALSE(rim.changed());
  EXPECT_EQ(open.F, before.F);
}

TEST(MeshRepair, ReorientsFlippedTrianglesAndAnInsideOutPieceOutward) {
  const TriMesh a = icosphere_mesh(3, 10.0);
  const TriMesh b = icosphere_mesh(2, 10.0, {30, 0, 0});
  const TriMesh good = concat(a, b);
  TriMesh m = good;
  int flipped = 0;
  for (int f = 0; f < m.F.rows(); ++f) {
    if (f >= a.F.rows() || f % 100 == 0) {
      std::swap(m.F(f, 1), m.F(f, 2));
      ++flipped;
    }
  }
  const MeshRepairReport r = repair_mesh(m);
  std::printf("flipped: %s\n", r.summary().c_str());
  EXPECT_EQ(r.faces_reoriented, flipped);  // 13 of a's triangles and all 320 of b's
  EXPECT_EQ(m.F, good.F);
  EXPECT_GT(signed_volume(m.V, m.F.topRows(a.F.rows())), 0);
  EXPECT_GT(signed_volume(m.V, m.F.bottomRows(b.F.rows())), 0);
}

TEST(MeshRepair, RemovesASmallDebrisPiece) {
  const TriMesh big = icosphere_mesh(3, 10.0);
  const TriMesh crumb = icosphere_mesh(1, 0.2, {20, 0, 0});  // 0.04 % of the area
  TriMesh m = concat(big, crumb);
  const MeshRepairReport kept = inspect_mesh(m, [] {
    MeshRepairOptions o;
    o.debris_area_fraction = 0;
    return o;
  }());
  EXPECT_FALSE(kept.changed()) << kept.summary();
  const MeshRepairReport r = repair_mesh(m);
  std::printf("debris: %s\n", r.summary().c_str());
  EXPECT_EQ(r.pieces_removed, 1);
  EXPECT_EQ(r.faces_removed_as_debris, crumb.num_faces());
  EXPECT_EQ(m.V, big.V);
  EXPECT_EQ(m.F, big.F);
}

TEST(MeshRepair, LeavesACleanMeshUntouchedAndInspectChangesNothing) {
  TriMesh box = box_mesh({-1, -2, -3}, {4, 5, 6});
  const TriMesh copy = box;
  const MeshRepairReport clean = repair_mesh(box);
  EXPECT_FALSE(clean.changed());
  EXPECT_EQ(clean.summary(), "nothing to repair");
  EXPECT_EQ(box.V, copy.V);
  EXPECT_EQ(box.F, copy.F);

  const TriMesh fin = sphere_with_fin(icosphere_mesh(2, 10.0));
  const MeshRepairReport found = inspect_mesh(fin);
  EXPECT_TRUE(found.changed());
  EXPECT_EQ(found.nonmanifold_edges, 1);
  EXPECT_EQ(count_nonmanifold_edges(fin.F), 1);  // still there
}

TEST(MeshRepair, RejectsBadOptionsAndBadMeshes) {
  TriMesh box = box_mesh({0, 0, 0}, {1, 1, 1});
  MeshRepairOptions o;
  o.merge_tolerance = -1;
  EXPECT_THROW(repair_mesh(box, o), InvalidArgument);
  o = {};
  o.debris_area_fraction = 1.5;
  EXPECT_THROW(repair_mesh(box, o), InvalidArgument);
  o = {};
  o.max_hole_diameter_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(repair_mesh(box, o), InvalidArgument);
  TriMesh bad = box;
  bad.F(0, 0) = 8;
  EXPECT_THROW(repair_mesh(bad), InvalidArgument);
  bad = box;
  bad.colors.resize(3, 3);
  EXPECT_THROW(repair_mesh(bad), InvalidArgument);
}

TEST(MeshRepair, GuessesTheUnitFromTheSize) {
  auto of_diagonal = [](double d) { return box_mesh({0, 0, 0}, {d, 0, 0}); };
  EXPECT_EQ(guess_unit_scale(of_diagonal(0.15), 100), 1000);  // metres
  EXPECT_EQ(guess_unit_scale(of_diagonal(12), 100), 10);      // centimetres
  EXPECT_EQ(guess_unit_scale(of_diagonal(3.9), 100), 25.4);   // inches
  EXPECT_EQ(guess_unit_scale(of_diagonal(100), 100), 1);
  EXPECT_EQ(guess_unit_scale(of_diagonal(40), 100), 1);    // within a factor 3
  EXPECT_EQ(guess_unit_scale(of_diagonal(280), 100), 1);   // within a factor 3
  EXPECT_EQ(guess_unit_scale(of_diagonal(5000), 100), 1);  // no factor shrinks
  EXPECT_THROW(guess_unit_scale(of_diagonal(1), 0), InvalidArgument);
  EXPECT_THROW(guess_unit_scale(TriMesh{}, 100), InvalidArgument);
}

}  // namespace
