// The real maxilla template (templates/real_templates.hpp, build_maxilla_template): closed bone +
// 14 crowns, the SCULPTOR extent, landmarks, faithfulness to ArtiSynth's sheets, build time.
// Needs ../shared/data (skipped without it). Set SCULPTOR_TEMPLATE_PICTURES=1 to write
// out/templates/maxilla_*.png.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>

#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/render/contact_sheet.hpp"
#include "sculptor/render/render.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace {

using Eigen::Vector3d;
namespace fs = std::filesystem;
using sculptor::TriMesh;

struct Built {
  sculptor::anatomy::BoneTemplate t;
  double seconds = 0;
  fs::path dynjaw;
};

const Built* built() {
  static std::optional<Built> b;
  static bool tried = false;
  if (!tried) {
    tried = true;
    const fs::path root = sculptor::templates::find_data_root();
    if (root.empty()) return nullptr;
    Built x;
    x.dynjaw = root / "skull" / "artisynth" / "dynjaw";
    const auto t0 = std::chrono::steady_clock::now();
    x.t = sculptor::templates::build_maxilla_template(x.dynjaw);
    x.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    b = std::move(x);
  }
  return b ? &*b : nullptr;
}

#define NEED_DATA()                                                                              \
  const Built* B = built();                                                                      \
  if (B == nullptr) GTEST_SKIP() << "../shared/data (ict-facekit/, skull/artisynth/dynjaw/) not found; " \
                                    "run from the repo root or set SCULPTOR_DATA_DIR"

// Pieces of a mesh as vertex ranges (the template's components are contiguous).
std::vector<std::vector<int>> face_pieces(const TriMesh& m) {
  const std::vector<int> root = sculptor::vertex_component_roots(m.F, m.num_vertices());
  std::map<int, int> id;
  std::vector<std::vector<int>> pieces;
  for (int f = 0; f < m.num_faces(); ++f) {
    auto [it, added] = id.try_emplace(root[m.F(f, 0)], static_cast<int>(pieces.size()));
    if (added) pieces.emplace_back();
    pieces[it->second].push_back(f);
  }
  return pieces;
}

double signed_volume(const TriMesh& m, const std::vector<int>& faces) {
  double v = 0;
  for (int f : faces) {
    const Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

Vector3d at(const TriMesh& m, int v) { return m.V.row(v).transpose(); }

Vector3d landmark(const sculptor::anatomy::BoneTemplate& t, const std::string& name) {
  for (const auto& l : t.skeletal)
    if (l.name == name) return at(t.mesh, l.vertex);
  ADD_FAILURE() << "no landmark " << name;
  return Vector3d::Zero();
}

TriMesh dynjaw_in_model_axes(const fs::path& dynjaw) {
  return sculptor::templates::read_dynjaw_mesh(dynjaw / "maxilla.obj");
}

TEST(MaxillaTemplate, ClosedManifoldOutwardBonePlusFourteenCrowns) {
  NEED_DATA();
  const TriMesh& m = B->t.mesh;
  // Every directed edge once and its reverse once: closed, edge-manifold, consistently wound.
  std::map<std::pair<int, int>, int> directed;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) ++directed[{m.F(f, k), m.F(f, (k + 1) % 3)}];
  int bad = 0;
  for (const auto& [e, n] : directed)
    if (n != 1 || directed.count({e.second, e.first}) == 0 || directed.at({e.second, e.first}) != 1) ++bad;
  EXPECT_EQ(bad, 0);
  // Vertex-manifold: the triangles around each vertex form one fan (one cycle of edges).
  std::vector<std::vector<int>> around(m.num_vertices());
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) around[m.F(f, k)].push_back(f);
  int pinched = 0;
  for (int v = 0; v < m.num_vertices(); ++v) {
    if (around[v].empty()) { ++pinched; continue; }
    std::map<int, int> next;  // link: the edge opposite v in each triangle, a -> b
    for (int f : around[v]) {
      int k = 0;
      while (m.F(f, k) != v) ++k;
      next[m.F(f, (k + 1) % 3)] = m.F(f, (k + 2) % 3);
    }
    int steps = 0, cur = next.begin()->first;
    do { cur = next.count(cur) ? next[cur] : -1; ++steps; } while (cur != next.begin()->first && cur >= 0 && steps <= static_cast<int>(next.size()));
    if (steps != static_cast<int>(next.size())) ++pinched;
  }
  EXPECT_EQ(pinched, 0);
  const auto pieces = face_pieces(m);
  ASSERT_EQ(pieces.size(), 15u);
  // Component 0 (the first vertices) is the bone, the largest; every piece is outward.
  EXPECT_EQ(m.F(pieces[0][0], 0) < m.F(pieces[1][0], 0), true);
  double bone_ml = signed_volume(m, pieces[0]) / 1000.0, teeth_ml = 0;
  for (std::size_t p = 1; p < pieces.size(); ++p) {
    const double v = signed_volume(m, pieces[p]);
    EXPECT_GT(v, 100.0) << "crown " << p;  // measured 173-587 mm^3
    EXPECT_LT(v, 700.0) << "crown " << p;
    teeth_ml += v / 1000.0;
  }
  std::cout << "maxilla template: " << m.num_vertices() << " v, " << m.num_faces() << " f; bone "
            << bone_ml << " ml, crowns " << teeth_ml << " ml, built in " << B->seconds << " s\n";
  // Measured (voxel 0.5 mm, 2 cores): 17492 v, bone 32.61 ml, crowns 5.26 ml, 5.0 s.
  EXPECT_NEAR(m.num_vertices(), 17500, 400);  // the official model's maxilla: 17.5k
  EXPECT_NEAR(bone_ml, 32.6, 2.5);
  EXPECT_NEAR(teeth_ml, 5.26, 0.3);
  EXPECT_LT(B->seconds, 20.0);  // 5.0 s measured; margin for a loaded machine
}

TEST(MaxillaTemplate, ExtentIsTheSculptorMaxilla) {
  NEED_DATA();
  const auto pieces = face_pieces(B->t.mesh);
  const TriMesh bone = sculptor::submesh(B->t.mesh, pieces[0]);
  const Vector3d lo = bone.V.colwise().minCoeff(), hi = bone.V.colwise().maxCoeff();
  // Measured: (-67.50, 48.96, -22.11) .. (67.52, 97.19, 53.26). The sheets reach Y 97.94
  // (vomer, dropped) / 96.3 (orbital rims), Z -62.2 (temporal region, cut 10 mm behind zygion
  // at Z -11.7) and X +-67.2; the band adds 0.9 mm.
  EXPECT_NEAR(lo.x(), -67.5, 1.0);
  EXPECT_NEAR(hi.x(), 67.5, 1.0);
  EXPECT_NEAR(hi.y(), 97.2, 1.0);   // orbital rims kept
  EXPECT_NEAR(lo.z(), -22.1, 1.0);  // the cut
  EXPECT_NEAR(hi.z(), 53.3, 1.0);
  EXPECT_GT(lo.y(), 47.0);  // the bone ends at the alveolar crest, above the crowns' edges (43.1)
  // Frontal processes (|X| 6-12 mm): sheets up to Y 89.97, measured 91.13 on the bone.
  double fp = -1e9;
  for (int v = 0; v < bone.num_vertices(); ++v)
    if (std::abs(bone.V(v, 0)) >= 6 && std::abs(bone.V(v, 0)) < 12) fp = std::max(fp, bone.V(v, 1));
  EXPECT_NEAR(fp, 91.1, 1.0);
}

TEST(MaxillaTemplate, FaithfulToTheSheets) {
  NEED_DATA();
  const auto pieces = face_pieces(B->t.mesh);
  const TriMesh bone = sculptor::submesh(B->t.mesh, pieces[0]);
  const auto d = sculptor::distance_stats(sculptor::surface_distances(bone.V, dynjaw_in_model_axes(B->dynjaw)));
  // Measured: mean 0.888, p95 1.047, max 1.648 mm (the band is 0.9 mm: the surface is offset
  // from the sheets by it; nothing spans a gap, which would show as a far vertex).
  EXPECT_NEAR(d.mean_mm, 0.89, 0.15);
  EXPECT_LT(d.p95_mm, 1.3);
  EXPECT_LT(d.max_mm, 2.2);
}

TEST(MaxillaTemplate, CrownsSitOnTheBone) {
  NEED_DATA();
  const TriMesh& m = B->t.mesh;
  const auto pieces = face_pieces(m);
  const TriMesh bone = sculptor::submesh(m, pieces[0]);
  sculptor::TriangleBvh bvh(bone.V, bone.F);
  for (std::size_t p = 1; p < pieces.size(); ++p) {
    std::set<int> vs;
    for (int f : pieces[p])
      for (int k = 0; k < 3; ++k) vs.insert(m.F(f, k));
    int inside = 0;
    double deepest = 0;
    for (int v : vs)
      if (bvh.inside(at(m, v))) ++inside, deepest = std::max(deepest, bvh.closest_point(at(m, v)).distance);
    // Measured: 11-22 % of each crown's vertices (the cervical ring) inside, at most 0.95 mm deep.
    EXPECT_GT(inside, 0) << "crown " << p << " does not touch the bone";
    EXPECT_LT(inside, 0.35 * static_cast<double>(vs.size())) << "crown " << p;
    EXPECT_LT(deepest, 1.5) << "crown " << p;
  }
}

TEST(MaxillaTemplate, LandmarksAreSane) {
  NEED_DATA();
  const auto& t = B->t;
  ASSERT_EQ(t.skeletal.size(), 15u);
  for (const auto& l : t.skeletal) {
    EXPECT_EQ(l.part, sculptor::anatomy::Part::Maxilla) << l.name;
    EXPECT_GE(l.vertex, 0) << l.name;
    EXPECT_LT(l.vertex, t.mesh.num_vertices()) << l.name;
  }
  const Vector3d ans = landmark(t, "ANS"), pns = landmark(t, "PNS"), a = landmark(t, "A_point"),
                 pr = landmark(t, "prosthion"), ie = landmark(t, "upper_incisor_edge");
  // Measured: ANS (-0.4, 65.7, 53.3), PNS (-0.1, 69.2, -2.1): 55.4 mm apart.
  EXPECT_NEAR((ans - pns).norm(), 55.4, 2.0);
  EXPECT_GT(ans.z(), pns.z() + 45.0);
  EXPECT_GT(ans.y(), a.y());
  EXPECT_GT(a.y(), pr.y());
  EXPECT_GT(pr.y(), ie.y());
  EXPECT_LT(a.z(), std::max(ans.z(), pr.z()));
  for (const Vector3d& q : {ans, pns, a, pr}) EXPECT_LT(std::abs(q.x()), 3.0);
  const char* pairs[] = {"orbitale", "infraorbital_foramen", "zygomatic_buttress", "upper_first_molar_cusp", "zygion"};
  for (const char* n : pairs) {
    const Vector3d l = landmark(t, std::string(n) + "_left"), r = landmark(t, std::string(n) + "_right");
    EXPECT_GT(l.x(), 5.0) << n;
    EXPECT_LT(r.x(), -5.0) << n;
    // The data is near-symmetric: measured mirror error <= 1.3 mm (orbitale).
    EXPECT_LT((l - Vector3d(-r.x(), r.y(), r.z())).norm(), 3.0) << n;
  }
  EXPECT_GT(landmark(t, "orbitale_left").y(), pr.y() + 30.0);
  EXPECT_GT(landmark(t, "orbitale_left").y(), landmark(t, "infraorbital_foramen_left").y());
  EXPECT_GT(landmark(t, "zygion_left").x(), landmark(t, "zygomatic_buttress_left").x());
  // Intermolar width (first-molar crown centres): measured 46.7 mm.
  const double molars = (landmark(t, "upper_first_molar_cusp_left") - landmark(t, "upper_first_molar_cusp_right")).norm();
  EXPECT_NEAR(molars, 41.0, 3.0);  // the cusps: measured 40.96 mm
}

TEST(MaxillaTemplate, Report) {
  NEED_DATA();
  const TriMesh& m = B->t.mesh;
  const auto pieces = face_pieces(m);
  const TriMesh bone = sculptor::submesh(m, pieces[0]);
  const TriMesh src = dynjaw_in_model_axes(B->dynjaw);
  std::cout << "bone " << bone.num_vertices() << " v; min " << bone.V.colwise().minCoeff() << " max "
            << bone.V.colwise().maxCoeff() << "\n";
  std::cout << "source min " << src.V.colwise().minCoeff() << " max " << src.V.colwise().maxCoeff() << "\n";
  for (const auto& l : B->t.skeletal) std::cout << l.name << " " << at(m, l.vertex).transpose() << "\n";
  // Bone vertices to the source sheets, and the source's kept sheets to the bone.
  const auto d = sculptor::distance_stats(sculptor::surface_distances(bone.V, src));
  std::cout << "bone->source mean " << d.mean_mm << " p95 " << d.p95_mm << " max " << d.max_mm << "\n";
  // Teeth in bone.
  sculptor::TriangleBvh bvh(bone.V, bone.F);
  for (std::size_t p = 1; p < pieces.size(); ++p) {
    std::set<int> vs;
    for (int f : pieces[p]) for (int k = 0; k < 3; ++k) vs.insert(m.F(f, k));
    int inside = 0; double deepest = 0, ymin = 1e9, ymax = -1e9;
    Vector3d c = Vector3d::Zero();
    for (int v : vs) {
      const Vector3d q = at(m, v);
      c += q; ymin = std::min(ymin, q.y()); ymax = std::max(ymax, q.y());
      if (bvh.inside(q)) { ++inside; deepest = std::max(deepest, bvh.closest_point(q).distance); }
    }
    c /= static_cast<double>(vs.size());
    std::cout << "tooth " << p << " c " << c.transpose() << " y " << ymin << ".." << ymax << " inside " << inside << "/" << vs.size() << " deepest " << deepest << "\n";
  }
  if (std::getenv("SCULPTOR_TEMPLATE_WRITE") != nullptr) {
    fs::create_directories("out/templates");
    sculptor::io::write_mesh("out/templates/maxilla.ply", m);
  }
}

}  // namespace

namespace {

sculptor::Image view_of(const std::vector<sculptor::RenderItem>& items, const sculptor::OrbitAngles& a,
                        const std::string& title) {
  sculptor::RenderOptions o;
  o.width = 700;
  o.height = 600;
  o.title = title;
  o.camera = sculptor::frame_scene(items, a, 700.0 / 600.0);
  return sculptor::render(items, o);
}

TEST(MaxillaTemplate, Pictures) {
  if (std::getenv("SCULPTOR_TEMPLATE_PICTURES") == nullptr)
    GTEST_SKIP() << "set SCULPTOR_TEMPLATE_PICTURES=1 to write out/templates/maxilla_*.png";
  NEED_DATA();
  const TriMesh& m = B->t.mesh;
  const auto pieces = face_pieces(m);
  std::vector<int> crown_faces;
  for (std::size_t p = 1; p < pieces.size(); ++p) crown_faces.insert(crown_faces.end(), pieces[p].begin(), pieces[p].end());
  std::vector<sculptor::RenderItem> tmpl{{.mesh = sculptor::submesh(m, pieces[0]), .color = sculptor::kBoneColor},
                                         {.mesh = sculptor::submesh(m, crown_faces), .color = {0.95, 0.95, 1.0}}};
  std::vector<sculptor::RenderItem> src{{.mesh = dynjaw_in_model_axes(B->dynjaw), .color = sculptor::kDefaultMeshColor}};
  const std::vector<std::pair<std::string, sculptor::OrbitAngles>> views{
      {"front", {0, 0}}, {"side", {-90, 0}}, {"below", {0, -89}}, {"three_quarter", {-40, 10}}};
  fs::create_directories("out/templates");
  std::vector<sculptor::Image> all;
  std::vector<std::string> labels;
  for (const auto& [name, a] : views) {
    const auto img = view_of(tmpl, a, "template " + name);
    sculptor::write_png("out/templates/maxilla_" + name + ".png", img);
    const auto ref = view_of(src, a, "maxilla.obj " + name);
    sculptor::write_png("out/templates/maxilla_source_" + name + ".png", ref);
    all.push_back(img);
    all.push_back(ref);
  }
  sculptor::write_png("out/templates/maxilla_sheet.png", sculptor::contact_sheet(all, {.columns = 2}));
  EXPECT_TRUE(fs::exists("out/templates/maxilla_sheet.png"));
}

}  // namespace
