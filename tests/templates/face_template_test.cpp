// build_face_template on ICT-FaceKit (../shared/data/ict-facekit): a closed, outward, genus-0
// head with eyeball, mouth-cavity and neck patches, UVs in [0,1]^2, ICT's modes on every vertex.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include <spdlog/spdlog.h>

#include "sculptor/core/geometry.hpp"
#include "sculptor/core/self_intersection.hpp"
#include "sculptor/render/render.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace fs = std::filesystem;
namespace st = sculptor::templates;

namespace {

const fs::path kIct = fs::path("..") / "shared" / "data" / "ict-facekit";

struct Built {
  sculptor::anatomy::FaceTemplate face;
  double seconds = 0.0;
};

const Built& built() {
  static const Built b = [] {
    Built r;
    const auto t0 = std::chrono::steady_clock::now();
    spdlog::set_level(spdlog::level::debug);
    r.face = st::build_face_template(kIct);
    spdlog::set_level(spdlog::level::info);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  }();
  return b;
}

#define REQUIRE_ICT()                                                                          \
  if (!fs::exists(kIct / "ict_facekit_shapes.npz"))                                           \
  GTEST_SKIP() << "ICT-FaceKit data absent: " << kIct << " (tests run from the repo root with " \
                  "../shared/data beside it)"

Eigen::Vector3d vpos(const sculptor::TriMesh& m, int i) { return m.V.row(i).transpose(); }

int vertex(const sculptor::anatomy::FaceTemplate& f, const std::string& name) {
  for (const auto& l : f.facial)
    if (l.name == name) return l.vertex;
  return -1;
}

}  // namespace

TEST(FaceTemplate, ClosedManifoldGenusZeroOutward) {
  REQUIRE_ICT();
  const auto& m = built().face.mesh;
  EXPECT_EQ(built().face.skin_vertices, 11248);
  // Measured: 11248 skin + 1511 patch vertices (25514 triangles); a loose band for mesher tweaks.
  EXPECT_GT(m.num_vertices(), 11248 + 300);
  EXPECT_LT(m.num_vertices(), 11248 + 3000);
  const auto bnd = sculptor::boundary_vertex_mask(m.F, m.num_vertices());
  EXPECT_EQ(std::count(bnd.begin(), bnd.end(), true), 0);
  EXPECT_EQ(sculptor::count_nonmanifold_edges(m.F), 0);
  // Consistent winding: every directed edge once (with the above, closed and oriented).
  std::set<std::pair<int, int>> half;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(half.emplace(m.F(f, k), m.F(f, (k + 1) % 3)).second);
  const auto roots = sculptor::vertex_component_roots(m.F, m.num_vertices());
  EXPECT_EQ(std::set<int>(roots.begin(), roots.end()).size(), 1u);
  const long edges = static_cast<long>(half.size()) / 2;
  EXPECT_EQ(m.num_vertices() - edges + m.num_faces(), 2);  // Euler characteristic, genus 0
  double volume = 0.0;
  for (int f = 0; f < m.num_faces(); ++f)
    volume += vpos(m, m.F(f, 0)).dot(vpos(m, m.F(f, 1)).cross(vpos(m, m.F(f, 2)))) / 6.0;
  EXPECT_GT(volume, 1e6);  // > 1 litre (mm^3)
  // Vertex-manifold too: every vertex's triangles form one fan (one cycle of neighbours).
  const auto nb = sculptor::vertex_neighbours(m.F, m.num_vertices());
  std::vector<int> corners(static_cast<size_t>(m.num_vertices()), 0);
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) ++corners[static_cast<size_t>(m.F(f, k))];
  for (int v = 0; v < m.num_vertices(); ++v) EXPECT_EQ(static_cast<size_t>(corners[static_cast<size_t>(v)]), nb[static_cast<size_t>(v)].size());
}

TEST(FaceTemplate, NoSelfIntersections) {
  REQUIRE_ICT();
  const sculptor::TriMesh& face = built().face.mesh;  // built outside the timed part (1 s when first called)
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(sculptor::count_self_intersections(face), 0);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("count_self_intersections: %.3f s for %d triangles\n", s, built().face.mesh.num_faces());
  EXPECT_LT(s, 0.5);  // measured 0.02-0.04 s (25.5k triangles, 2 cores); the goal is 0.5 s
}

TEST(FaceTemplate, PatchesEyeballMouthCavity) {
  REQUIRE_ICT();
  const auto& f = built().face;
  const auto& m = f.mesh;
  // Patch triangle quality (measured minimum: see the report printed here).
  double min_angle = 180.0;
  for (int t = 22288; t < m.num_faces(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d o = vpos(m, m.F(t, k)), a = vpos(m, m.F(t, (k + 1) % 3)) - o,
                            b = vpos(m, m.F(t, (k + 2) % 3)) - o;
      min_angle = std::min(min_angle, std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / 3.141592653589793);
    }
  std::printf("patches: %d vertices, %d triangles, min angle %.1f deg, build %.2f s\n",
              m.num_vertices() - f.skin_vertices, m.num_faces() - 22288, min_angle, built().seconds);
  EXPECT_GT(min_angle, 10.0);  // measured 12.8 (mouth cap corners; eyes 29.7, neck 26.5)
  // Eye patch vertices near the eye loops' centres lie on a sphere: fit one through them.
  for (const double side : {1.0, -1.0}) {
    std::vector<int> ids;
    for (int v = f.skin_vertices; v < m.num_vertices(); ++v)
      if ((vpos(m, v) - Eigen::Vector3d(side * 31.7, 34.8, 90.7)).norm() < 20) ids.push_back(v);
    ASSERT_GT(ids.size(), 30u);
    Eigen::MatrixXd A(static_cast<Eigen::Index>(ids.size()), 4);
    Eigen::VectorXd b(A.rows());
    for (size_t i = 0; i < ids.size(); ++i) {
      const Eigen::Vector3d p = vpos(m, ids[i]);
      A.row(static_cast<Eigen::Index>(i)) << 2 * p.x(), 2 * p.y(), 2 * p.z(), 1;
      b(static_cast<Eigen::Index>(i)) = p.squaredNorm();
    }
    const Eigen::Vector4d x = A.colPivHouseholderQr().solve(b);
    const Eigen::Vector3d c = x.head<3>();
    const double r = std::sqrt(x(3) + c.squaredNorm());
    double worst = 0.0;
    for (int v : ids) worst = std::max(worst, std::abs((vpos(m, v) - c).norm() - r));
    EXPECT_LT(worst, 0.5) << "eye side " << side;
    // ICT's sclera: least-squares radius 15.76 mm; the cap passes 1.55 mm lower, under the lids
    // (measured 14.21 mm).
    EXPECT_NEAR(r, 14.21, 0.1);
    EXPECT_NEAR(c.y(), 36.0, 1.0);  // centre (+-31.2, 36.0, 79.8)
    EXPECT_NEAR(c.x(), side * 31.2, 1.0);
  }
  // Mouth: the patch's centre (deepest on the midline, |x| < 2 mm) is the default recess
  // (3 mm since the cap must pass in front of the incisors) behind the loop's mean depth,
  // 103.2 mm (measured 100.15 at 3 mm; 93.21 at 10 mm, the corners then reached 91.4).
  double zmin = 1e9, zall = 1e9;
  for (int v = f.skin_vertices; v < m.num_vertices(); ++v)
    if ((vpos(m, v) - Eigen::Vector3d(0, -33.6, 103.2)).norm() < 30) {
      zall = std::min(zall, m.V(v, 2));
      if (std::abs(m.V(v, 0)) < 2) zmin = std::min(zmin, m.V(v, 2));
    }
  const double recess = sculptor::templates::FaceTemplateOptions{}.mouth_recess_mm;
  EXPECT_NEAR(zmin, 103.2 - recess, 0.3);
  EXPECT_GT(zall, 103.2 - recess - 4.0);
}

TEST(FaceTemplate, UvPerCornerInUnitSquare) {
  REQUIRE_ICT();
  const auto& m = built().face.mesh;
  ASSERT_EQ(m.F_uv.rows(), m.F.rows());
  EXPECT_GE(m.F_uv.minCoeff(), 0);
  EXPECT_LT(m.F_uv.maxCoeff(), m.UV.rows());
  EXPECT_GE(m.UV.minCoeff(), 0.0);
  EXPECT_LE(m.UV.maxCoeff(), 1.0);
  // The face tile keeps ICT's layout scaled by 0.75: iBUG 30 (pronasale) uses a corner there.
  const int prn = built().face.ibug68(30);
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k)
      if (m.F(f, k) == prn) {
        EXPECT_LE(m.UV(m.F_uv(f, k), 0), 0.75);
        EXPECT_LE(m.UV(m.F_uv(f, k), 1), 0.75);
      }
}

TEST(FaceTemplate, ModesOnEveryVertex) {
  REQUIRE_ICT();
  const auto& f = built().face;
  ASSERT_EQ(f.identity.size(), 100u);
  ASSERT_EQ(f.expressions.size(), 53u);
  ASSERT_EQ(f.expression_names.size(), 53u);
  EXPECT_EQ(f.expression_names[0], "browDown_L");
  for (const auto& d : f.identity) EXPECT_EQ(d.rows(), f.mesh.num_vertices());
  for (const auto& d : f.expressions) EXPECT_EQ(d.rows(), f.mesh.num_vertices());
  // jawOpen moves the mouth patch with the lips (ICT: up to 42 mm on the skin).
  int jaw = -1;
  for (size_t e = 0; e < f.expression_names.size(); ++e)
    if (f.expression_names[e] == "jawOpen") jaw = static_cast<int>(e);
  ASSERT_GE(jaw, 0);
  const auto& d = f.expressions[static_cast<size_t>(jaw)];
  EXPECT_TRUE(d.allFinite());
  EXPECT_GT(d.bottomRows(f.mesh.num_vertices() - f.skin_vertices).rowwise().squaredNorm().maxCoeff(), 25.0);
  const auto lean = st::build_face_template(kIct, {.identity = false, .expressions = false});
  EXPECT_TRUE(lean.identity.empty());
  EXPECT_TRUE(lean.expressions.empty());
  EXPECT_EQ(lean.mesh.V, f.mesh.V);
}

TEST(FaceTemplate, LandmarksAndHandedness) {
  REQUIRE_ICT();
  const auto& f = built().face;
  const auto& m = f.mesh;
  ASSERT_EQ(f.ibug68.size(), 68);
  // Model frame: +X is the subject's left. iBUG 36 = right exocanthion, 45 = left.
  EXPECT_LT(m.V(f.ibug68(36), 0), 0.0);
  EXPECT_GT(m.V(f.ibug68(45), 0), 0.0);
  const char* names[] = {"soft_nasion",       "pronasale",        "subnasale",          "labrale_superius",
                         "stomion",           "labrale_inferius", "soft_B",             "soft_pogonion",
                         "soft_menton",       "exocanthion_left", "exocanthion_right",  "endocanthion_left",
                         "endocanthion_right", "cheilion_left",   "cheilion_right"};
  ASSERT_EQ(f.facial.size(), 15u);
  for (const char* n : names) {
    const int v = vertex(f, n);
    ASSERT_GE(v, 0) << n;
    EXPECT_LT(v, f.skin_vertices) << n;
  }
  for (const auto& l : f.facial) EXPECT_EQ(l.part, sculptor::anatomy::Part::Face);
  // Pairs mirror each other in x (ICT's neutral is exactly symmetric: measured 0 mm).
  for (const char* base : {"exocanthion", "endocanthion", "cheilion"}) {
    const Eigen::Vector3d l = vpos(m, vertex(f, std::string(base) + "_left"));
    const Eigen::Vector3d r = vpos(m, vertex(f, std::string(base) + "_right"));
    EXPECT_NEAR(l.x(), -r.x(), 0.01) << base;
    EXPECT_NEAR(l.y(), r.y(), 0.01) << base;
    EXPECT_NEAR(l.z(), r.z(), 0.01) << base;
    EXPECT_GT(l.x(), 10.0) << base;
  }
  // Midline points: x = 0, and the profile order of the lower face.
  auto y = [&](const char* n) { return m.V(vertex(f, n), 1); };
  auto z = [&](const char* n) { return m.V(vertex(f, n), 2); };
  for (const char* n : {"soft_nasion", "pronasale", "subnasale", "labrale_superius", "stomion", "labrale_inferius",
                        "soft_B", "soft_pogonion", "soft_menton"})
    EXPECT_NEAR(m.V(vertex(f, n), 0), 0.0, 0.5) << n;
  EXPECT_GT(y("soft_nasion"), y("pronasale"));
  EXPECT_GT(y("pronasale"), y("subnasale"));
  EXPECT_GT(y("labrale_inferius"), y("soft_B"));
  EXPECT_GT(y("soft_B"), y("soft_pogonion"));
  EXPECT_GT(y("soft_pogonion"), y("soft_menton"));
  EXPECT_LT(z("soft_B"), z("soft_pogonion"));
  EXPECT_LT(z("soft_B"), z("labrale_inferius"));
}

TEST(FaceTemplate, BuildTime) {
  REQUIRE_ICT();
  (void)built();
  std::printf("build_face_template: %.2f s\n", built().seconds);
  EXPECT_LT(built().seconds, 5.0);  // measured 1.0-1.35 s (ICT read ~0.8 s) on 2 shared cores; x4 margin
}

TEST(FaceTemplate, Pictures) {
  REQUIRE_ICT();
  const auto& m = built().face.mesh;
  const fs::path dir = fs::path("out") / "templates";
  fs::create_directories(dir);
  sculptor::TriMesh plain;
  plain.V = m.V;
  plain.F = m.F;
  const std::vector<sculptor::RenderItem> items{{.mesh = plain, .name = "face", .color = sculptor::kSkinColor}};
  const Eigen::Vector3d c = sculptor::scene_bounds(items).center();
  struct Shot {
    const char* name;
    sculptor::RenderOptions o;
  };
  std::vector<Shot> shots{{"front", {.view = sculptor::View::Front}}, {"side", {.view = sculptor::View::Side}}};
  sculptor::RenderOptions below;
  below.camera = sculptor::Camera{.eye = c + Eigen::Vector3d(0, -420, -380), .target = c, .up = Eigen::Vector3d::UnitY()};
  shots.push_back({"below_behind", below});
  sculptor::RenderOptions mouth;
  mouth.camera = sculptor::Camera{.eye = Eigen::Vector3d(0, -33, 260), .target = Eigen::Vector3d(0, -33, 100),
                                  .up = Eigen::Vector3d::UnitY(), .fov_y_deg = 20};
  shots.push_back({"mouth_eyes", mouth});
  for (auto& s : shots) {
    const sculptor::Image im = sculptor::render(items, s.o);
    int drawn = 0;
    for (int i = 0; i < im.width * im.height; ++i) drawn += im.rgba[static_cast<size_t>(4 * i)] < 250;
    EXPECT_GT(drawn, im.width * im.height / 10) << s.name;
    sculptor::write_png(dir / (std::string("face_") + s.name + ".png"), im);
  }
}
