// The real templates together (build_real_templates): bones placed in the model frame, the face
// over them, and virtual-LUCY subjects generated on them. Needs ../shared/data (skipped without).
// SCULPTOR_TEMPLATE_PICTURES=1 writes out/templates/head_*.png.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/templates.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/self_intersection.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/render/contact_sheet.hpp"
#include "sculptor/render/render.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace sculptor::templates {
namespace {

namespace sa = sculptor::anatomy;

struct RealTemplatesTest : ::testing::Test {
  static void SetUpTestSuite() {
    const auto root = find_data_root();
    if (root.empty()) return;
    t = load_or_build_real_templates(root);
  }
  void SetUp() override {
    if (!t) GTEST_SKIP() << "../shared/data (ict-facekit, skull/artisynth/dynjaw) not found: real templates not built";
  }
  static inline std::shared_ptr<const sa::RealTemplates> t;
};

// Bone vertices outside the closed face, and the smallest skin-to-bone clearance, mm.
std::pair<int, double> outside_and_clearance(const sa::Subject& s) {
  const TriangleBvh face(s.face.V, s.face.F);
  int outside = 0;
  double clearance = 1e300;
  for (const TriMesh* b : {&s.mandible, &s.maxilla})
    for (Eigen::Index v = 0; v < b->V.rows(); ++v) {
      const Eigen::Vector3d p = b->V.row(v).transpose();
      if (!face.inside(p)) ++outside;
      clearance = std::min(clearance, face.closest_point(p).distance);
    }
  return {outside, clearance};
}

TEST_F(RealTemplatesTest, Summary) {
  sa::AnatomyOptions o;
  o.templates = t;
  const sa::Subject s = sa::generate_subject(sa::AnatomyParams{}, o);
  const auto [outside, clearance] = outside_and_clearance(s);
  std::printf("face %d v, mandible %d v, maxilla %d v; bone vertices outside the face %d, min clearance %.2f mm\n",
              s.face.num_vertices(), s.mandible.num_vertices(), s.maxilla.num_vertices(), outside, clearance);
  const sa::Measurements m = sa::measure(s);
  std::printf("mean: SNA %.1f SNB %.1f ANB %.1f gonial %.1f ramus %.1f bigonial %.1f bicondylar %.1f overjet %.1f overbite %.1f\n",
              m.sna_deg, m.snb_deg, m.anb_deg, m.gonial_angle_deg, m.ramus_height_mm, m.bigonial_width_mm,
              m.bicondylar_width_mm, m.overjet_mm, m.overbite_mm);
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const sa::AnatomyParams p = sa::sample_params(seed);
    const auto t0 = std::chrono::steady_clock::now();
    const sa::Subject r = sa::generate_subject(p, o);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const sa::Measurements q = sa::measure(r);
    const auto [out, cl] = outside_and_clearance(r);
    std::printf("seed %d: %.0f ms; SNA %.1f/%.1f SNB %.1f/%.1f ANB %.1f/%.1f bigonial %.1f/%.1f overjet %.1f/%.1f; outside %d, clearance %.2f; self-int face %d\n",
                int(seed), ms, q.sna_deg, p.sna_deg, q.snb_deg, p.snb_deg, q.anb_deg, p.sna_deg - p.snb_deg,
                q.bigonial_width_mm, p.bigonial_width_mm, q.overjet_mm, p.overjet_mm, out, cl,
                count_self_intersections(r.face));
  }
}

TEST_F(RealTemplatesTest, Pictures) {
  if (std::getenv("SCULPTOR_TEMPLATE_PICTURES") == nullptr)
    GTEST_SKIP() << "set SCULPTOR_TEMPLATE_PICTURES=1 to write out/templates/head_*.png";
  sa::AnatomyOptions o;
  o.templates = t;
  std::vector<Image> views;
  for (std::uint64_t seed : {0u, 3u}) {
    const sa::Subject s = sa::generate_subject(seed == 0 ? sa::AnatomyParams{} : sa::sample_params(seed), o);
    TriMesh skull = s.mandible;
    const int n = skull.num_vertices();
    skull.V.conservativeResize(n + s.maxilla.num_vertices(), 3);
    skull.V.bottomRows(s.maxilla.num_vertices()) = s.maxilla.V;
    skull.F.conservativeResize(skull.num_faces() + s.maxilla.num_faces(), 3);
    skull.F.bottomRows(s.maxilla.num_faces()) = s.maxilla.F.array() + n;
    for (const View v : {View::Front, View::Side, View::ThreeQuarter}) {
      RenderOptions ro;
      ro.width = ro.height = 480;
      ro.view = v;
      views.push_back(render(skull_face_overlay(skull, s.face), ro));
    }
  }
  std::filesystem::create_directories("out/templates");
  write_png("out/templates/head_sheet.png", contact_sheet(views, {}));
}

}  // namespace
}  // namespace sculptor::templates
