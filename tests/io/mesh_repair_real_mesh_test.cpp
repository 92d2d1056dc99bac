// repair_mesh and guess_unit_scale (core/mesh_repair.hpp) on the real ArtiSynth skull meshes of
// ../shared/data/skull/artisynth (read with io::read_mesh, hence in test_io); skipped where the
// folder is absent.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>

#include "sculptor/core/geometry.hpp"
#include "sculptor/core/mesh_repair.hpp"
#include "sculptor/io/mesh_io.hpp"

namespace sculptor {
namespace {
namespace fs = std::filesystem;

const fs::path kArtisynth = "../shared/data/skull/artisynth";

double total_area(const TriMesh& m) {
  return face_areas(m.V, m.F).sum();
}

struct Repaired {
  TriMesh input, mesh;
  MeshRepairReport report;
};

// Reads kArtisynth / name and repairs it with the default options, printing the numbers;
// nullopt where the file is absent.
std::optional<Repaired> read_and_repair(const char* name) {
  const fs::path path = kArtisynth / name;
  if (!fs::exists(path)) return std::nullopt;
  Repaired r{io::read_mesh(path), {}, {}};
  r.mesh = r.input;
  r.report = repair_mesh(r.mesh);
  std::printf("%s: %d -> %d vertices, %d -> %d triangles, area %.1f -> %.1f mm^2: %s\n", name,
              r.input.num_vertices(), r.mesh.num_vertices(), r.input.num_faces(),
              r.mesh.num_faces(), total_area(r.input), total_area(r.mesh),
              r.report.summary().c_str());
  return r;
}

TEST(MeshRepairRealMesh, DynjawJawBecomesTwoManifold) {
  const auto r = read_and_repair("dynjaw/jaw.obj");
  if (!r)
    GTEST_SKIP() << kArtisynth / "dynjaw/jaw.obj"
                 << " not found (shared data absent)";
  EXPECT_EQ(count_nonmanifold_edges(r->input.F), 2);
  EXPECT_EQ(r->report.nonmanifold_edges, 2);
  EXPECT_EQ(count_nonmanifold_edges(r->mesh.F), 0);
  EXPECT_EQ(r->report.boundary_loops_left, 0);
  for (bool b : boundary_vertex_mask(r->mesh.F, r->mesh.num_vertices())) ASSERT_FALSE(b);
  // The defect is one triangle folded onto its neighbours: a few vertices and triangles at most.
  EXPECT_LE(std::abs(r->mesh.num_vertices() - r->input.num_vertices()), 5);
  EXPECT_LE(std::abs(r->mesh.num_faces() - r->input.num_faces()), 5);
  EXPECT_NEAR(total_area(r->mesh), total_area(r->input), 1e-3 * total_area(r->input));
  const MeshRepairReport again = inspect_mesh(r->mesh);
  EXPECT_FALSE(again.changed()) << again.summary();  // repair is idempotent here
}

TEST(MeshRepairRealMesh, DynjawMaxillaKeepsItsCutRimOpen) {
  const auto r = read_and_repair("dynjaw/maxilla.obj");
  if (!r)
    GTEST_SKIP() << kArtisynth / "dynjaw/maxilla.obj"
                 << " not found (shared data absent)";
  EXPECT_GT(r->report.boundary_loops_left, 0);
  EXPECT_EQ(count_nonmanifold_edges(r->mesh.F), 0);
  // Nothing significant lost: at most 1 % of the triangles or of the area.
  EXPECT_GE(r->mesh.num_faces(), 0.99 * r->input.num_faces());
  EXPECT_GE(total_area(r->mesh), 0.99 * total_area(r->input));
}

TEST(MeshRepairRealMesh, DynjawCraniumLosesItsNonManifoldEdges) {
  const auto r = read_and_repair("dynjaw/cranium.obj");
  if (!r)
    GTEST_SKIP() << kArtisynth / "dynjaw/cranium.obj"
                 << " not found (shared data absent)";
  EXPECT_EQ(r->report.nonmanifold_edges, 3);
  EXPECT_EQ(count_nonmanifold_edges(r->mesh.F), 0);
  EXPECT_GE(total_area(r->mesh), 0.99 * total_area(r->input));
}

TEST(MeshRepairRealMesh, BadinMeshesAreInMetres) {
  const fs::path dir = kArtisynth / "badin";
  if (!fs::exists(dir)) GTEST_SKIP() << dir << " not found (shared data absent)";
  int meshes = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".obj") continue;
    const TriMesh m = io::read_mesh(entry.path());
    const double scale = guess_unit_scale(m, 100);
    const double diagonal = (m.V.colwise().maxCoeff() - m.V.colwise().minCoeff()).norm();
    std::printf("%s: diagonal %.4f -> scale %g\n", entry.path().filename().c_str(), diagonal,
                scale);
    EXPECT_EQ(scale, 1000) << entry.path();
    ++meshes;
  }
  EXPECT_GE(meshes, 1);
  for (const char* name : {"jaw.obj", "maxilla.obj", "cranium.obj", "hyoid.obj"}) {
    const fs::path path = kArtisynth / "dynjaw" / name;
    if (fs::exists(path)) {
      EXPECT_EQ(guess_unit_scale(io::read_mesh(path), 100), 1) << path;  // millimetres
    }
  }
}

}  // namespace
}  // namespace sculptor
