// build_face_template: ICT-FaceKit's skin closed into one genus-0 head surface (issue #16,
// docs/plans/real-templates.md step A).
//
// Patches (after the skin's 11248 vertices, in this order): left eye, right eye, mouth, neck.
//   eyes   the 42-vertex loop's disk lies on ICT's eyeball: a sphere fitted (least squares) to
//          that eye's sclera vertices, its radius lowered to pass under ICT's lids (eye_patch);
//          meshed in the stereographic plane of the sphere about the loop's mean direction
//          (conformal, so good triangles stay good on the sphere).
//   lips   ICT's closed lips cross each other by < 0.05 mm near the mouth corners: those
//          vertices are pulled 0.05 mm into their lip first (the only change to ICT's skin).
//   mouth  the 74-vertex loop seen along +Z: rings that step back behind the loop and narrow
//          (mostly across the mouth), then a cap whose centre lies mouth_recess_mm behind the
//          loop's mean depth: a slot-shaped cavity, a height field over the loop's outline.
//   neck   the 54-vertex loop: a cap over its best-fit plane, heights harmonic in the loop's.
// Patch vertices carry identity / expression offsets as harmonic (uniform graph Laplacian)
// combinations of their loop's offsets.
//
// UV (ICT's per-corner layout, tiles u in [0,1] = M_Face and [1,2] = M_BackHead), repacked into
// [0,1]^2 keeping each tile's aspect (a square texture stays square per tile):
//   face tile       (u, v)  ->  (0.75 u, 0.75 v)                  [0, 0.75]^2
//   back-head tile  (u, v)  ->  (0.75 + 0.25 (u - 1), 0.25 v)     [0.75, 1] x [0, 0.25]
//   patches         their own boxes in [0.75, 1] x [0.25, 1], 0.1875 high each, bottom to
//                   top: left eye, right eye, mouth, neck (the patch's 2D mesh, scaled to fit).
// The loop vertices get a second UV (a seam) for the patch's corners.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <numbers>
#include <set>

#include <Eigen/Dense>
#include <fmt/core.h>
#include <spdlog/spdlog.h>

#include "patch_mesh.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/self_intersection.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/learning/expression_basis.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace sculptor::templates {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr int kSkinVertices = 11248;
// ICT's boundary loops of the skin, by their smallest vertex id (plan §1.1).
constexpr int kEyeLeftFirst = 6548, kEyeRightFirst = 6590, kMouthFirst = 6632;
// Sclera vertices (M_ScleraLeft / M_ScleraRight of generic_neutral_mesh.obj); the iris vertices
// (22221-23020, 23791-24590) are left out: they are not on the eyeball's sphere (up to 3.7 mm off).
constexpr int kScleraLeft[2] = {21451, 22220}, kScleraRight[2] = {23021, 23790};
constexpr int kNarrowFace = 6706;  // vertices 0-6705: the narrow face (README)
constexpr double kFaceTileScale = 0.75;
constexpr double kLipStepMm = 0.05;
constexpr int kLipMaxSteps = 60;

struct Patch {
  std::string name;
  std::vector<int> loop;                      // skin vertex ids, the patch's boundary order
  std::vector<Vector3d> interior;             // new vertices
  std::vector<Vector2d> param;                // 2D position of every local vertex (loop first)
  std::vector<std::array<int, 3>> triangles;  // local ids: < loop.size() loop, then interior
  Eigen::MatrixXd weights;                    // interior x loop harmonic weights
};

Vector3d row(const Eigen::MatrixX3d& V, int i) { return V.row(i).transpose(); }

// Boundary loops of the skin, each in the direction of its triangles' boundary half-edges.
std::vector<std::vector<int>> boundary_loops(const Eigen::MatrixX3i& F) {
  std::set<std::pair<int, int>> half;
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) half.emplace(F(f, k), F(f, (k + 1) % 3));
  std::map<int, int> next;
  for (const auto& [a, b] : half)
    if (!half.count({b, a})) {
      SCULPTOR_CHECK(!next.count(a), FormatError, "ICT skin: vertex {} starts two boundary edges", a);
      next[a] = b;
    }
  std::vector<std::vector<int>> loops;
  std::set<int> used;
  for (const auto& [start, unused] : next) {
    (void)unused;
    if (used.count(start)) continue;
    std::vector<int> loop;
    int v = start;
    do {
      loop.push_back(v);
      used.insert(v);
      const auto it = next.find(v);
      SCULPTOR_CHECK(it != next.end(), FormatError, "ICT skin: boundary open at vertex {}", v);
      v = it->second;
    } while (v != start && loop.size() <= next.size());
    loops.push_back(std::move(loop));
  }
  return loops;
}

// Least-squares sphere |p - c|^2 = r^2 (algebraic fit, then the mean distance as radius).
std::pair<Vector3d, double> fit_sphere(const Eigen::MatrixX3d& V, int first, int last) {
  const int n = last - first + 1;
  Eigen::MatrixXd A(n, 4);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const Vector3d p = row(V, first + i);
    A.row(i) << 2 * p.x(), 2 * p.y(), 2 * p.z(), 1.0;
    b(i) = p.squaredNorm();
  }
  const Eigen::Vector4d x = A.colPivHouseholderQr().solve(b);
  const Vector3d c = x.head<3>();
  double r = 0.0;
  for (int i = 0; i < n; ++i) r += (row(V, first + i) - c).norm();
  return {c, r / n};
}

// Reverses loop and its 2D points when the polygon is clockwise; checks that it is simple.
void make_ccw(std::vector<int>& loop, std::vector<Vector2d>& poly, const std::string& name) {
  SCULPTOR_CHECK(detail::polygon_is_simple(poly), FormatError,
                 "ICT skin: the {} loop is not a simple polygon in its patch's plane", name);
  if (detail::signed_area(poly) < 0) {
    std::reverse(loop.begin(), loop.end());
    std::reverse(poly.begin(), poly.end());
  }
}

// The eye patch's sphere: ICT's eyeball centre c, and a radius just inside the skin around the
// opening. ICT's lids dip into its eyeball (its loop lies 0.7-1.3 mm inside the fitted sphere,
// lid vertices next to it up to 1.1 mm), so a cap at the fitted radius would cross them: the
// radius is the least distance from c of a skin vertex in the opening's cone (loop vertices
// included), less kEyeClearanceMm.
constexpr double kEyeClearanceMm = 0.25;

Patch eye_patch(const std::string& name, std::vector<int> loop, const Eigen::MatrixX3d& V, const Vector3d& c,
                double fitted_r, double& r) {
  Vector3d axis = Vector3d::Zero();
  for (int v : loop) axis += (row(V, v) - c).normalized();
  axis.normalize();
  double cos_cone = 1.0;
  for (int v : loop) cos_cone = std::min(cos_cone, (row(V, v) - c).normalized().dot(axis));
  cos_cone = std::cos(std::acos(cos_cone) + 2.0 * std::numbers::pi / 180.0);
  r = fitted_r;
  for (int i = 0; i < kSkinVertices; ++i) {
    const Vector3d d = row(V, i) - c;
    const double len = d.norm();
    if (len < fitted_r + 5.0 && d.dot(axis) >= cos_cone * len) r = std::min(r, len);
  }
  r -= kEyeClearanceMm;
  const Vector3d e1 = Vector3d::UnitY().cross(axis).normalized(), e2 = axis.cross(e1);
  std::vector<Vector2d> poly;
  for (int v : loop) {
    const Vector3d u = (row(V, v) - c).normalized();
    poly.emplace_back(u.dot(e1) / (1 + u.dot(axis)), u.dot(e2) / (1 + u.dot(axis)));
  }
  make_ccw(loop, poly, name);
  const detail::PolygonMesh m = detail::mesh_polygon(poly);
  Patch p{name, loop, {}, m.points, m.triangles, {}};
  for (size_t i = static_cast<size_t>(m.boundary); i < m.points.size(); ++i) {
    const Vector2d& q = m.points[i];
    const double s = q.squaredNorm();
    p.interior.push_back(c + r * ((2 * q.x() * e1 + 2 * q.y() * e2 + (1 - s) * axis) / (1 + s)).normalized());
  }
  return p;
}

Patch neck_patch(std::vector<int> loop, const Eigen::MatrixX3d& V) {
  Vector3d o = Vector3d::Zero();
  for (int v : loop) o += row(V, v);
  o /= static_cast<double>(loop.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (int v : loop) C += (row(V, v) - o) * (row(V, v) - o).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  const Vector3d n = eig.eigenvectors().col(0), e1 = eig.eigenvectors().col(2), e2 = n.cross(e1);
  std::vector<Vector2d> poly;
  for (int v : loop) poly.emplace_back((row(V, v) - o).dot(e1), (row(V, v) - o).dot(e2));
  make_ccw(loop, poly, "neck");
  const detail::PolygonMesh m = detail::mesh_polygon(poly);
  Patch p{"neck", loop, {}, m.points, m.triangles, {}};
  const Eigen::MatrixXd W = detail::harmonic_weights(m.triangles, static_cast<int>(m.points.size()), m.boundary);
  Eigen::VectorXd h(m.boundary);
  for (int i = 0; i < m.boundary; ++i) h(i) = (row(V, loop[static_cast<size_t>(i)]) - o).dot(n);
  const Eigen::VectorXd hi = W * h;
  for (Eigen::Index i = 0; i < hi.size(); ++i) {
    const Vector2d& q = m.points[static_cast<size_t>(m.boundary + i)];
    p.interior.push_back(o + q.x() * e1 + q.y() * e2 + hi(i) * n);
  }
  return p;
}

Patch mouth_patch(std::vector<int> loop, const Eigen::MatrixX3d& V, double recess) {
  std::vector<Vector2d> poly;
  for (int v : loop) poly.emplace_back(V(v, 0), V(v, 1));
  make_ccw(loop, poly, "mouth");
  const int nb = static_cast<int>(loop.size());
  Vector2d c = Vector2d::Zero();
  double mean_z = 0.0, edge = 0.0;
  for (int i = 0; i < nb; ++i) {
    c += poly[static_cast<size_t>(i)];
    mean_z += V(loop[static_cast<size_t>(i)], 2);
    edge += (row(V, loop[static_cast<size_t>(i)]) - row(V, loop[static_cast<size_t>((i + 1) % nb)])).norm();
  }
  c /= nb;
  mean_z /= nb;
  edge /= nb;
  // Rings: 60 % of the depth, one ring per loop edge length of depth; the slot narrows by 25 %
  // of its height (Y) and 5 % of its width (X) at the last ring (more squeezes the cap's corners
  // into slivers: 50 % / 10 % gave a least angle of 8.8 degrees, these 12.8).
  const double wall = 0.6 * recess;
  const int rings = std::max(2, static_cast<int>(std::lround(wall / edge)));
  Patch p{"mouth", loop, {}, {}, {}, {}};
  std::vector<Vector2d> ring2d = poly;
  std::vector<double> ring_z(static_cast<size_t>(nb));
  for (int i = 0; i < nb; ++i) ring_z[static_cast<size_t>(i)] = V(loop[static_cast<size_t>(i)], 2);
  p.param = poly;
  auto local3 = [&](int k, int i) {  // local id of ring k's vertex i (ring 0 = the loop)
    return k * nb + i;
  };
  std::vector<Vector3d> all(poly.size());
  for (int i = 0; i < nb; ++i) all[static_cast<size_t>(i)] = row(V, loop[static_cast<size_t>(i)]);
  for (int k = 1; k <= rings; ++k) {
    const double t = static_cast<double>(k) / rings;
    for (int i = 0; i < nb; ++i) {
      const Vector2d d = poly[static_cast<size_t>(i)] - c;
      const Vector2d q = c + Vector2d((1 - 0.05 * t) * d.x(), (1 - 0.25 * t) * d.y());
      p.param.push_back(q);
      all.emplace_back(q.x(), q.y(), ring_z[static_cast<size_t>(i)] - wall * t);
    }
    for (int i = 0; i < nb; ++i) {
      const int a0 = local3(k - 1, i), a1 = local3(k - 1, (i + 1) % nb), b0 = local3(k, i), b1 = local3(k, (i + 1) % nb);
      const double d01 = (all[static_cast<size_t>(a0)] - all[static_cast<size_t>(b1)]).squaredNorm();
      const double d10 = (all[static_cast<size_t>(a1)] - all[static_cast<size_t>(b0)]).squaredNorm();
      if (d01 <= d10) {
        p.triangles.push_back({a0, a1, b1});
        p.triangles.push_back({a0, b1, b0});
      } else {
        p.triangles.push_back({a0, a1, b0});
        p.triangles.push_back({a1, b1, b0});
      }
    }
  }
  // Cap over the last ring.
  std::vector<Vector2d> last(p.param.end() - nb, p.param.end());
  const detail::PolygonMesh cap = detail::mesh_polygon(last);
  const int base = (rings + 1) * nb;
  auto cap_local = [&](int j) { return j < nb ? local3(rings, j) : base + (j - nb); };
  for (const auto& t : cap.triangles) p.triangles.push_back({cap_local(t[0]), cap_local(t[1]), cap_local(t[2])});
  const int ncap = static_cast<int>(cap.points.size());
  const Eigen::MatrixXd W = detail::harmonic_weights(cap.triangles, ncap, nb);
  const Eigen::VectorXd bub = detail::bubble(cap.triangles, ncap, nb);
  Eigen::VectorXd zb(nb);
  for (int i = 0; i < nb; ++i) zb(i) = all[static_cast<size_t>(local3(rings, i))].z();
  const Eigen::VectorXd zi = W * zb;
  Eigen::Index top = 0;
  bub.tail(ncap - nb).maxCoeff(&top);
  const double extra = (mean_z - recess) - zi(top);  // the centre ends exactly `recess` back
  for (int j = nb; j < ncap; ++j) {
    const Vector2d& q = cap.points[static_cast<size_t>(j)];
    p.param.push_back(q);
    all.emplace_back(q.x(), q.y(), zi(j - nb) + extra * bub(j));
  }
  p.interior.assign(all.begin() + nb, all.end());
  return p;
}

double min_angle_deg(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F, int first_face) {
  double best = 180.0;
  for (int f = first_face; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Vector3d o = row(V, F(f, k)), a = row(V, F(f, (k + 1) % 3)) - o, b = row(V, F(f, (k + 2) % 3)) - o;
      best = std::min(best, std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / std::numbers::pi);
    }
  return best;
}

}  // namespace

anatomy::FaceTemplate build_face_template(const std::filesystem::path& ict_dir, const FaceTemplateOptions& options) {
  SCULPTOR_CHECK(std::isfinite(options.mouth_recess_mm) && options.mouth_recess_mm > 0 && options.mouth_recess_mm <= 30,
                 InvalidArgument, "FaceTemplateOptions::mouth_recess_mm = {}: expected (0, 30] mm",
                 options.mouth_recess_mm);
  const auto t0 = std::chrono::steady_clock::now();
  const learning::IctFaceKit ict = learning::read_ict_facekit(ict_dir);
  const auto obj_path = ict_dir / "generic_neutral_mesh.obj";
  const TriMesh obj = io::read_obj(obj_path);
  SCULPTOR_CHECK(obj.F_uv.rows() == obj.F.rows() && obj.UV.rows() > 0, FormatError, "{}: no per-corner UVs (vt)",
                 obj_path.string());
  Eigen::MatrixX3d N = ict.neutral;
  const Eigen::MatrixX3i& SF = ict.skin_faces;

  // Handedness (model frame: +X = subject's left): iBUG 36 is the right exocanthion.
  SCULPTOR_CHECK(N(ict.ibug68[36], 0) < 0 && N(ict.ibug68[45], 0) > 0, FormatError,
                 "{}: iBUG 36 (right exocanthion) at x = {:.1f}, 45 at x = {:.1f}: the mesh is mirrored",
                 ict_dir.string(), N(ict.ibug68[36], 0), N(ict.ibug68[45], 0));

  // The OBJ's skin triangles, in order, are read_ict_facekit's skin_faces: take their F_uv rows.
  Eigen::MatrixX3i skin_fuv(SF.rows(), 3);
  {
    Eigen::Index s = 0;
    for (int f = 0; f < obj.num_faces(); ++f) {
      if (obj.F.row(f).maxCoeff() >= kSkinVertices) continue;
      SCULPTOR_CHECK(s < SF.rows() && obj.F.row(f) == SF.row(s), FormatError,
                     "{}: skin triangle {} differs from read_ict_facekit's", obj_path.string(), s);
      skin_fuv.row(s++) = obj.F_uv.row(f);
    }
    SCULPTOR_CHECK(s == SF.rows(), FormatError, "{}: {} skin triangles, expected {}", obj_path.string(), s, SF.rows());
  }

  // ICT's closed lips cross each other near the mouth corners (124 triangle pairs, x 16-23 mm):
  // pull the crossing triangles' vertices into their own lip, kLipStepMm along the vertex normal
  // per step, until no pair is left.
  {
    TriMesh skin;
    skin.V = N.topRows(kSkinVertices);
    skin.F = SF;
    const SeparationReport sep = separate_self_intersections(skin, kLipStepMm, kLipMaxSteps);
    SCULPTOR_CHECK(sep.pairs_left == 0, NumericalError, "{}: {} crossing skin triangle pairs left after {} separation steps",
                   ict_dir.string(), sep.pairs_left, sep.steps);
    N.topRows(kSkinVertices) = skin.V;
    spdlog::debug("build_face_template: {} crossing skin pairs separated in {} steps, vertices moved <= {:.2f} mm",
                  sep.pairs_first, sep.steps, sep.max_move_mm);
  }

  // Loops.
  std::map<std::string, std::vector<int>> loops;
  for (auto& loop : boundary_loops(SF)) {
    const int first = *std::min_element(loop.begin(), loop.end());
    const std::string name = first == kEyeLeftFirst    ? "eye_left"
                             : first == kEyeRightFirst ? "eye_right"
                             : first == kMouthFirst    ? "mouth"
                                                       : "neck";
    SCULPTOR_CHECK(!loops.count(name), FormatError, "ICT skin: two {} boundary loops", name);
    loops[name] = std::move(loop);
  }
  const std::map<std::string, size_t> expected{{"eye_left", 42}, {"eye_right", 42}, {"mouth", 74}, {"neck", 54}};
  for (const auto& [name, n] : expected)
    SCULPTOR_CHECK(loops.count(name) && loops[name].size() == n, FormatError,
                   "ICT skin: the {} boundary loop has {} vertices, expected {}", name,
                   loops.count(name) ? loops[name].size() : 0, n);

  // Eyeball spheres; the left sclera is the one at +X.
  SCULPTOR_CHECK(N.rows() > kScleraRight[1], FormatError, "{}: {} vertices, no eyeballs", ict_dir.string(), N.rows());
  const auto [c_left, r_left] = fit_sphere(N, kScleraLeft[0], kScleraLeft[1]);
  const auto [c_right, r_right] = fit_sphere(N, kScleraRight[0], kScleraRight[1]);
  SCULPTOR_CHECK(c_left.x() > 10 && c_right.x() < -10 && r_left > 8 && r_left < 20 && r_right > 8 && r_right < 20,
                 FormatError, "{}: eyeball spheres ({}, r {}) and ({}, r {}) are not two eyes", ict_dir.string(),
                 c_left.x(), r_left, c_right.x(), r_right);

  std::vector<Patch> patches;
  double cap_left = 0, cap_right = 0;
  patches.push_back(eye_patch("eye_left", loops["eye_left"], N, c_left, r_left, cap_left));
  patches.push_back(eye_patch("eye_right", loops["eye_right"], N, c_right, r_right, cap_right));
  spdlog::debug("build_face_template: eyeballs ({:.2f}, {:.2f}, {:.2f}) r {:.2f} -> cap r {:.2f}, ({:.2f}, {:.2f}, "
                "{:.2f}) r {:.2f} -> cap r {:.2f}",
                c_left.x(), c_left.y(), c_left.z(), r_left, cap_left, c_right.x(), c_right.y(), c_right.z(), r_right,
                cap_right);
  patches.push_back(mouth_patch(loops["mouth"], N, options.mouth_recess_mm));
  patches.push_back(neck_patch(loops["neck"], N));

  // Assemble V, F.
  anatomy::FaceTemplate out;
  out.skin_vertices = kSkinVertices;
  int nv = kSkinVertices, nf = static_cast<int>(SF.rows());
  for (const auto& p : patches) {
    nv += static_cast<int>(p.interior.size());
    nf += static_cast<int>(p.triangles.size());
  }
  TriMesh& mesh = out.mesh;
  mesh.V.resize(nv, 3);
  mesh.V.topRows(kSkinVertices) = N.topRows(kSkinVertices);
  mesh.F.resize(nf, 3);
  mesh.F.topRows(SF.rows()) = SF;
  std::vector<std::vector<int>> global(patches.size());  // local -> global vertex id
  {
    int v = kSkinVertices, f = static_cast<int>(SF.rows());
    for (size_t pi = 0; pi < patches.size(); ++pi) {
      Patch& p = patches[pi];
      auto& g = global[pi];
      g = p.loop;
      for (const Vector3d& q : p.interior) {
        mesh.V.row(v) = q.transpose();
        g.push_back(v++);
      }
      // Winding: the patch must hold the skin's boundary half-edge a -> b as b -> a.
      const int a = p.loop[0], b = p.loop[1];
      bool skin_ab = false;
      for (int s = 0; s < SF.rows() && !skin_ab; ++s)
        for (int k = 0; k < 3; ++k)
          if (SF(s, k) == a && SF(s, (k + 1) % 3) == b) skin_ab = true;
      bool patch_ab = false;
      for (const auto& t : p.triangles)
        for (int k = 0; k < 3; ++k)
          if (t[static_cast<size_t>(k)] == 0 && t[static_cast<size_t>((k + 1) % 3)] == 1) patch_ab = true;
      if (skin_ab == patch_ab)
        for (auto& t : p.triangles) std::swap(t[1], t[2]);
      for (const auto& t : p.triangles) {
        mesh.F.row(f++) << g[static_cast<size_t>(t[0])], g[static_cast<size_t>(t[1])], g[static_cast<size_t>(t[2])];
      }
      p.weights = detail::harmonic_weights(p.triangles, static_cast<int>(p.param.size()),
                                           static_cast<int>(p.loop.size()));
    }
  }

  // UV: the skin's vt rows (sorted, compacted) repacked, then one row per patch vertex.
  {
    std::vector<int> used(static_cast<size_t>(skin_fuv.size()));
    for (Eigen::Index i = 0; i < skin_fuv.size(); ++i) used[static_cast<size_t>(i)] = skin_fuv.data()[i];
    std::sort(used.begin(), used.end());
    used.erase(std::unique(used.begin(), used.end()), used.end());
    std::map<int, int> remap;
    int npatch_uv = 0;
    for (const auto& p : patches) npatch_uv += static_cast<int>(p.param.size());
    mesh.UV.resize(static_cast<Eigen::Index>(used.size()) + npatch_uv, 2);
    for (size_t i = 0; i < used.size(); ++i) {
      remap[used[i]] = static_cast<int>(i);
      const double u = obj.UV(used[i], 0), w = obj.UV(used[i], 1);
      SCULPTOR_CHECK(u >= 0 && u <= 2 && w >= 0 && w <= 1, FormatError, "{}: skin vt {} = ({}, {}) outside the two tiles",
                     obj_path.string(), used[i] + 1, u, w);
      if (u < 1.0) mesh.UV.row(static_cast<Eigen::Index>(i)) << kFaceTileScale * u, kFaceTileScale * w;
      else mesh.UV.row(static_cast<Eigen::Index>(i)) << kFaceTileScale + (1 - kFaceTileScale) * (u - 1),
          (1 - kFaceTileScale) * w;
    }
    mesh.F_uv.resize(nf, 3);
    for (Eigen::Index f = 0; f < SF.rows(); ++f)
      for (int k = 0; k < 3; ++k) mesh.F_uv(f, k) = remap.at(skin_fuv(f, k));
    int uv = static_cast<int>(used.size()), f = static_cast<int>(SF.rows());
    const double box_h = (1.0 - (1 - kFaceTileScale)) / static_cast<double>(patches.size()), margin = 0.005;
    for (size_t pi = 0; pi < patches.size(); ++pi) {
      const Patch& p = patches[pi];
      Vector2d lo = p.param[0], hi = p.param[0];
      for (const auto& q : p.param) {
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
      const Vector2d box_lo(kFaceTileScale + margin, (1 - kFaceTileScale) + box_h * static_cast<double>(pi) + margin);
      const Vector2d box_size(1 - kFaceTileScale - 2 * margin, box_h - 2 * margin);
      const double s = std::min(box_size.x() / (hi - lo).x(), box_size.y() / (hi - lo).y());
      const int first_uv = uv;
      for (const auto& q : p.param) mesh.UV.row(uv++) = (box_lo + s * (q - lo)).transpose();
      for (const auto& t : p.triangles) {
        mesh.F_uv.row(f++) << first_uv + t[0], first_uv + t[1], first_uv + t[2];
      }
    }
  }

  // Offsets: skin rows from ICT, patch rows harmonic in their loop's.
  auto extend = [&](const Eigen::MatrixX3d& skin) {
    Eigen::MatrixX3d d(nv, 3);
    d.topRows(kSkinVertices) = skin;
    for (size_t pi = 0; pi < patches.size(); ++pi) {
      const Patch& p = patches[pi];
      Eigen::MatrixXd b(static_cast<Eigen::Index>(p.loop.size()), 3);
      for (size_t i = 0; i < p.loop.size(); ++i) b.row(static_cast<Eigen::Index>(i)) = skin.row(p.loop[i]);
      const Eigen::MatrixXd x = p.weights * b;
      for (Eigen::Index i = 0; i < x.rows(); ++i)
        d.row(global[pi][p.loop.size() + static_cast<size_t>(i)]) = x.row(i);
    }
    return d;
  };
  if (options.identity)
    for (const auto& m : ict.identity) out.identity.push_back(extend(m));
  if (options.expressions) {
    for (const auto& m : ict.offsets) out.expressions.push_back(extend(m));
    out.expression_names = ict.names;
  }

  // Landmarks.
  out.ibug68.resize(68);
  for (int k = 0; k < 68; ++k) out.ibug68(k) = ict.ibug68[static_cast<size_t>(k)];
  auto ib = [&](int k) { return ict.ibug68[static_cast<size_t>(k)]; };
  // Midline extremes of the narrow face (ICT's neutral is exactly symmetric: x = 0 there).
  auto midline = [&](double y_lo, double y_hi, double z_min, bool most_anterior, bool lowest = false) {
    int best = -1;
    for (int i = 0; i < kNarrowFace; ++i) {
      if (std::abs(N(i, 0)) > 0.5 || N(i, 1) <= y_lo || N(i, 1) >= y_hi || N(i, 2) < z_min) continue;
      const bool better = best < 0 || (lowest ? N(i, 1) < N(best, 1)
                                              : (most_anterior ? N(i, 2) > N(best, 2) : N(i, 2) < N(best, 2)));
      if (better) best = i;
    }
    SCULPTOR_CHECK(best >= 0, FormatError, "ICT skin: no midline vertex in y ({}, {})", y_lo, y_hi);
    return best;
  };
  const int li = ib(57);
  // Soft pogonion: most anterior midline point 5-35 mm below labrale inferius.
  const int pg = midline(N(li, 1) - 35, N(li, 1) - 5, 60, true);
  // Soft B: deepest midline point between labrale inferius and soft pogonion.
  const int sb = midline(N(pg, 1), N(li, 1), 60, false);
  // Soft menton: lowest midline point of the chin's front 10 mm (z >= z_pg - 10), below pogonion
  // (on ICT's neutral this is iBUG 8; the contour turns past 45 degrees from vertical there).
  const int me = midline(N(pg, 1) - 40, N(pg, 1), N(pg, 2) - 10, false, true);
  auto fl = [&](const char* name, int v) { out.facial.push_back({name, anatomy::Part::Face, v}); };
  fl("soft_nasion", ib(27));
  fl("pronasale", ib(30));
  fl("subnasale", ib(33));
  fl("labrale_superius", ib(51));
  fl("stomion", ib(62));
  fl("labrale_inferius", li);
  fl("soft_B", sb);
  fl("soft_pogonion", pg);
  fl("soft_menton", me);
  fl("exocanthion_left", ib(45));
  fl("exocanthion_right", ib(36));
  fl("endocanthion_left", ib(42));
  fl("endocanthion_right", ib(39));
  fl("cheilion_left", ib(54));
  fl("cheilion_right", ib(48));

  // Closed and outward.
  const auto bnd = boundary_vertex_mask(mesh.F, nv);
  const auto open = std::count(bnd.begin(), bnd.end(), true);
  SCULPTOR_CHECK(open == 0, NumericalError, "build_face_template: {} vertices on open edges after closing", open);
  double volume = 0.0;
  for (int f = 0; f < nf; ++f) volume += row(mesh.V, mesh.F(f, 0)).dot(row(mesh.V, mesh.F(f, 1)).cross(row(mesh.V, mesh.F(f, 2))));
  SCULPTOR_CHECK(volume > 0, NumericalError, "build_face_template: the closed face has volume {} mm^3 (inward)",
                 volume / 6);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::debug("build_face_template: {} v, {} f ({} patch v), volume {:.0f} ml, min patch angle {:.1f} deg, {:.2f} s",
                nv, nf, nv - kSkinVertices, volume / 6000, min_angle_deg(mesh.V, mesh.F, static_cast<int>(SF.rows())),
                secs);
  return out;
}

}  // namespace sculptor::templates
