// Maxilla: a smooth union of signed-distance primitives (alveolar ridge, palate, maxillary
// bodies, zygomatic buttresses, orbital rims, frontal processes, ANS) minus the nasal cavity
// and the orbits, shrink-wrapped by a sphere grid about an interior centre (a radial graph, so
// the bone is closed and cannot intersect itself); upper crowns as separate components.
#include "anatomy/geometry.hpp"

namespace sculptor::anatomy::detail {

namespace {
double smin(double a, double b, double k) {
  const double h = std::clamp(0.5 + 0.5 * (b - a) / k, 0.0, 1.0);
  return b + (a - b) * h - k * h * (1.0 - h);
}
double smax(double a, double b, double k) { return -smin(-a, -b, k); }
double capsule(const Vector3d& p, const Vector3d& a, const Vector3d& b, double r) {
  const Vector3d ab = b - a;
  const double h = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - a - h * ab).norm() - r;
}
double ellipsoid(const Vector3d& p, const Vector3d& c, const Vector3d& r) {
  const Vector3d q = (p - c).cwiseQuotient(r);
  const double k0 = q.norm(), k1 = (p - c).cwiseQuotient(r.cwiseProduct(r)).norm();
  return k1 > 0 ? k0 * (k0 - 1.0) / k1 : -r.minCoeff();
}

struct MaxillaSdf {
  std::vector<std::pair<Vector3d, Vector3d>> ridge_low, ridge_high, sym_caps;
  std::vector<double> sym_r;
  double y_ans = 0, zf = 5, half_w = 27;

  explicit MaxillaSdf(const Layout& lay) {
    const AnatomyParams& p = lay.p;
    y_ans = kNasion.y() - p.upper_face_height_mm;
    half_w = 0.5 * p.arch_width_mm;
    // Crowns are in the shifted frame; the SDF is evaluated in the maxilla's own frame.
    std::vector<Vector3d> arch;
    for (int k = 13; k >= 7; --k) arch.push_back(lay.teeth.upper[k].cervix());
    for (int k = 0; k < 7; ++k) arch.push_back(lay.teeth.upper[k].cervix());
    for (Vector3d& a : arch) a.z() -= lay.maxilla_shift_z;
    for (size_t i = 0; i + 1 < arch.size(); ++i) {
      const Vector3d lo(0, 8.0, 0);
      ridge_low.emplace_back(arch[i] + lo, arch[i + 1] + lo);
      Vector3d a = arch[i], b = arch[i + 1];
      // At the A-point height, but clear of the crowns where the teeth sit high (a short
      // upper incisor height lifts the molars' cervix toward the ridge).
      a.y() = std::max(y_ans - 6, a.y() + 8.0);
      b.y() = std::max(y_ans - 6, b.y() + 8.0);
      a.x() *= 0.92;
      b.x() *= 0.92;
      ridge_high.emplace_back(a, b);
    }
    auto both = [&](Vector3d a, Vector3d b, double r) {
      sym_caps.emplace_back(a, b);
      sym_r.push_back(r);
      a.x() = -a.x();
      b.x() = -b.x();
      sym_caps.emplace_back(a, b);
      sym_r.push_back(r);
    };
    const double z = zf;
    both({30, y_ans - 2, z - 26}, {47, y_ans + 22, z - 22}, 6.0);       // zygomatic buttress
    both({52, -3, z - 28}, {61, -4, z - 52}, 4.5);                     // zygomatic arch stub
    both({12, 6, z - 6}, {26, 1, z - 9}, 3.2);                         // infraorbital rim
    both({26, 1, z - 9}, {40, 4, z - 15}, 3.2);
    both({40, 4, z - 15}, {46, 14, z - 20}, 3.4);                      // lateral rim
    both({13, y_ans + 8, z - 5}, {9, 22, z - 8}, 4.0);                 // frontal process
  }

  double operator()(const Vector3d& p) const {
    const double z = zf;
    double d = 1e9;
    for (const auto& s : ridge_low) d = std::min(d, capsule(p, s.first, s.second, 5.0));
    double hi = 1e9;
    for (const auto& s : ridge_high) hi = std::min(hi, capsule(p, s.first, s.second, 7.0));
    d = smin(d, hi, 3.0);
    const double z_pns = z - 52;
    d = smin(d, ellipsoid(p, {0, y_ans - 4, 0.5 * (z + z_pns)}, {half_w - 3, 4.0, 26}), 3.0);
    d = smin(d, ellipsoid(p, {22, y_ans + 10, z - 22}, {17, 17, 20}), 4.0);
    d = smin(d, ellipsoid(p, {-22, y_ans + 10, z - 22}, {17, 17, 20}), 4.0);
    d = smin(d, ellipsoid(p, {48, -1, z - 24}, {8, 11, 13}), 3.0);
    d = smin(d, ellipsoid(p, {-48, -1, z - 24}, {8, 11, 13}), 3.0);
    for (size_t i = 0; i < sym_caps.size(); ++i)
      d = smin(d, capsule(p, sym_caps[i].first, sym_caps[i].second, sym_r[i]), 3.0);
    d = smax(d, -ellipsoid(p, {0, y_ans + 15, z - 18}, {10.5, 15, 32}), 2.0);  // nasal cavity
    d = smax(d, -ellipsoid(p, {30, 15, z - 24}, {15, 14, 15}), 2.0);           // orbits
    d = smax(d, -ellipsoid(p, {-30, 15, z - 24}, {15, 14, 15}), 2.0);
    d = smin(d, capsule(p, {0, y_ans, z - 12}, {0, y_ans + 0.3, z - 0.5}, 2.2), 1.5);  // ANS
    return d;
  }
};

// Outermost surface crossing along c + r d: sphere tracing inward from 100 mm (steps shrunk
// because the smooth union is not an exact distance), then bisection.
double outermost_radius(const MaxillaSdf& sdf, const Vector3d& c, const Vector3d& d) {
  double r = 100, prev = 100;
  double f = sdf(c + r * d);
  while (f >= 0 && r > 0) {
    prev = r;
    r -= std::max(0.7 * f, 0.2);
    f = sdf(c + r * d);
  }
  double r_in = std::max(r, 0.0), r_out = prev;
  for (int it = 0; it < 30; ++it) {
    const double m = 0.5 * (r_in + r_out);
    (sdf(c + m * d) < 0 ? r_in : r_out) = m;
  }
  return r_in;
}

Vector3d sphere_dir(const SphereGrid& g, int vertex) {
  if (vertex == 0) return {0, -1, 0};
  if (vertex == g.rings * g.segments + 1) return {0, 1, 0};
  const int r = (vertex - 1) / g.segments, k = (vertex - 1) % g.segments;
  const double th = kPi * (r + 1.0) / (g.rings + 1.0);  // from the bottom pole
  const double ph = 2.0 * kPi * k / g.segments;                 // 0 = front (+z)
  return {std::sin(th) * std::sin(ph), -std::cos(th), std::sin(th) * std::cos(ph)};
}
}  // namespace



SphereGrid maxilla_grid(int target_vertices) {
  const double bone = std::max(300.0, target_vertices - 14.0 * kCrownVertices);
  SphereGrid g;
  g.rings = std::max(8, static_cast<int>(std::lround(std::sqrt(bone / 2.0))));
  g.rings |= 1;  // odd: the equator ring exists (A-point)
  g.segments = 2 * g.rings;
  return g;
}

void place_maxilla(Layout& lay, const SphereGrid& g, int a_vertex) {
  // A-point without shift, then the closed-form shift along z that puts it on the SNA ray.
  Layout tmp = lay;
  tmp.maxilla_shift_z = 0;
  tmp.teeth = make_dentition(lay.p, 0);
  const MaxillaSdf sdf(tmp);
  const Vector3d c = maxilla_center(lay.p);
  const Vector3d d = sphere_dir(g, a_vertex);
  const double r_in = outermost_radius(sdf, c, d);
  const Vector3d a = c + r_in * d;
  const Vector3d ns = kSella - kNasion;
  const double beta = std::atan2(ns.y(), ns.z()) + rad(lay.p.sna_deg);  // NA direction (z, y)
  const double t = (a.y() - kNasion.y()) / std::sin(beta);
  lay.maxilla_shift_z = kNasion.z() + t * std::cos(beta) - a.z();
  lay.teeth = make_dentition(lay.p, lay.maxilla_shift_z);
}

TriMesh build_maxilla(const Layout& lay, const SphereGrid& g, int threads) {
  const MaxillaSdf sdf(lay);
  const Vector3d c = maxilla_center(lay.p);
  const int n = g.rings * g.segments + 2;
  std::vector<Vector3d> V(static_cast<size_t>(n));
  // Bisection on the same coarse bracket for every vertex, so that the A-point found by
  // place_maxilla is bit-identical to the mesh vertex.
#pragma omp parallel for num_threads(threads) schedule(dynamic, 64)
  for (int i = 0; i < n; ++i) {
    const Vector3d d = sphere_dir(g, i);
    const double r_in = outermost_radius(sdf, c, d);
    V[i] = c + r_in * d + Vector3d(0, 0, lay.maxilla_shift_z);
  }
  std::vector<Eigen::Vector3i> F;
  const int S = g.segments;
  auto ring = [&](int r, int k) { return 1 + r * S + (k % S); };
  // Rings go upward from the bottom pole and k turns from +z toward +x: (east, north) is
  // outward.
  for (int k = 0; k < S; ++k) F.emplace_back(0, ring(0, k + 1), ring(0, k));
  for (int r = 0; r + 1 < g.rings; ++r)
    for (int k = 0; k < S; ++k) {
      F.emplace_back(ring(r, k), ring(r, k + 1), ring(r + 1, k + 1));
      F.emplace_back(ring(r, k), ring(r + 1, k + 1), ring(r + 1, k));
    }
  for (int k = 0; k < S; ++k) F.emplace_back(n - 1, ring(g.rings - 1, k), ring(g.rings - 1, k + 1));
  for (const Tooth& t : lay.teeth.upper) append_crown(t, true, kCrownRings, kCrownSegments, V, F);
  return to_mesh(V, F);
}

}  // namespace sculptor::anatomy::detail
