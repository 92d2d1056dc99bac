// build_mandible_template on ArtiSynth dynjaw (../shared/data; skipped when absent).
// SCULPTOR_TEMPLATE_PICTURES=1 also renders out/templates/mandible_{front,side,top}.png.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/render/contact_sheet.hpp"
#include "sculptor/render/image.hpp"
#include "sculptor/render/render.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace sculptor::templates {
namespace {

using Eigen::Vector3d;

TriMesh model_axes(const TriMesh& in) {  // dynjaw (x, y, z) -> (x, z, -y)
  TriMesh m;
  m.V.resize(in.V.rows(), 3);
  m.V.col(0) = in.V.col(0);
  m.V.col(1) = in.V.col(2);
  m.V.col(2) = -in.V.col(1);
  m.F = in.F;
  return m;
}

double signed_volume(const TriMesh& m) {
  double v = 0;
  for (int f = 0; f < m.num_faces(); ++f)
    v += m.V.row(m.F(f, 0)).dot(m.V.row(m.F(f, 1)).cross(m.V.row(m.F(f, 2))));
  return v / 6.0;
}

// Pieces (faces of each vertex component), in the order of their first vertex.
std::vector<TriMesh> pieces(const TriMesh& m) {
  const auto root = vertex_component_roots(m.F, m.num_vertices());
  std::map<int, std::vector<int>> faces;
  std::map<int, int> first;
  for (int v = m.num_vertices() - 1; v >= 0; --v) first[root[v]] = v;
  for (int f = 0; f < m.num_faces(); ++f) faces[root[m.F(f, 0)]].push_back(f);
  std::vector<std::pair<int, TriMesh>> out;
  for (auto& [r, fs] : faces) out.push_back({first[r], submesh(m, fs)});
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<TriMesh> res;
  for (auto& p : out) res.push_back(p.second);
  return res;
}

TriMesh concatenate(const std::vector<TriMesh>& parts) {
  TriMesh out;
  int nv = 0, nf = 0;
  for (const auto& p : parts) nv += p.num_vertices(), nf += p.num_faces();
  out.V.resize(nv, 3);
  out.F.resize(nf, 3);
  int ov = 0, of = 0;
  for (const auto& p : parts) {
    out.V.middleRows(ov, p.num_vertices()) = p.V;
    out.F.middleRows(of, p.num_faces()) = p.F.array() + ov;
    ov += p.num_vertices(), of += p.num_faces();
  }
  return out;
}

bool closed_manifold(const TriMesh& m) {
  if (count_nonmanifold_edges(m.F) != 0) return false;
  const auto b = boundary_vertex_mask(m.F, m.num_vertices());
  return std::none_of(b.begin(), b.end(), [](bool x) { return x; });
}

class MandibleTemplate : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto root = find_data_root();
    if (root.empty()) return;
    dir_ = new std::filesystem::path(root / "skull" / "artisynth" / "dynjaw");
    const auto t0 = std::chrono::steady_clock::now();
    result_ = new anatomy::BoneTemplate(build_mandible_template(*dir_));
    seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  static void TearDownTestSuite() {
    delete result_;
    delete dir_;
    result_ = nullptr;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (result_ == nullptr) GTEST_SKIP() << "../shared/data (ArtiSynth dynjaw) is absent";
  }
  static Vector3d lm(const std::string& name) {
    for (const auto& l : result_->skeletal)
      if (l.name == name) return result_->mesh.V.row(l.vertex).transpose();
    ADD_FAILURE() << "no landmark " << name;
    return Vector3d::Zero();
  }
  static inline anatomy::BoneTemplate* result_ = nullptr;
  static inline std::filesystem::path* dir_ = nullptr;
  static inline double seconds_ = 0;
};

TEST_F(MandibleTemplate, ClosedManifoldOutwardBoneFirst) {
  const TriMesh& m = result_->mesh;
  EXPECT_TRUE(closed_manifold(m));
  const auto ps = pieces(m);
  ASSERT_GE(ps.size(), 2u);
  double total = 0;
  for (const auto& p : ps) {
    EXPECT_GT(signed_volume(p), 0.0);  // every piece outward
    total += signed_volume(p);
  }
  std::printf("pieces %zu, bone %d v, all %d v, volume %.1f ml (bone %.1f), build %.2f s\n", ps.size(),
              ps[0].num_vertices(), m.num_vertices(), total / 1000, signed_volume(ps[0]) / 1000, seconds_);
  for (std::size_t i = 1; i < ps.size(); ++i) EXPECT_GT(signed_volume(ps[0]), 20 * signed_volume(ps[i]));
}

TEST_F(MandibleTemplate, Pictures) {
  const char* env = std::getenv("SCULPTOR_TEMPLATE_PICTURES");
  if (env == nullptr || std::string(env) != "1") GTEST_SKIP() << "set SCULPTOR_TEMPLATE_PICTURES=1";
  const auto ps = pieces(result_->mesh);
  std::vector<RenderItem> items{{.mesh = ps[0], .color = kBoneColor}};
  std::vector<TriMesh> crowns(ps.begin() + 1, ps.end());
  for (std::size_t i = 0; i < crowns.size(); ++i) {
    const double a = double(i) / std::max<std::size_t>(1, crowns.size() - 1);
    items.push_back({.mesh = crowns[i], .color = Vector3d(0.3 + 0.6 * a, 0.5, 0.9 - 0.6 * a)});
  }
  std::filesystem::create_directories("out/templates");
  for (auto [v, n] : {std::pair{View::Front, "front"}, {View::Side, "side"}, {View::Top, "top"}}) {
    RenderOptions o;
    o.view = v;
    o.title = std::string("mandible template, ") + n;
    write_png(std::string("out/templates/mandible_") + n + ".png", render(items, o));
  }
  // With the upper teeth of maxilla.obj, side view.
  const auto up = pieces(model_axes(io::read_obj(*dir_ / "maxilla.obj")));
  std::vector<TriMesh> teeth;
  for (const auto& p : up)
    if (p.num_vertices() >= 100 && p.num_vertices() <= 400 && closed_manifold(p) && p.V.col(1).mean() < 58)
      teeth.push_back(p);
  items.push_back({.mesh = concatenate(teeth), .color = Vector3d(0.9, 0.9, 0.95)});
  RenderOptions o;
  o.view = View::Side;
  o.title = "mandible + upper teeth (bite)";
  write_png("out/templates/mandible_bite.png", render(items, o));
  SUCCEED();
}

}  // namespace
}  // namespace sculptor::templates
