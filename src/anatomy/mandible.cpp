// Mandible: a plate over (u, v) in [0,1]^2 (u from the left posterior ramus border through the
// symphysis to the right one, v from the lower border to the upper contour), thickened along
// its normal into two sheets glued at a rounded rim; lower crowns as separate components.
#include <algorithm>
#include <array>

#include "anatomy/geometry.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::anatomy::detail {

namespace {
double grid_u(double s) { return s - 0.4 * std::sin(2 * kPi * s) / (2 * kPi); }
double grid_v(double s) { return s - 0.7 * std::sin(2 * kPi * s) / (2 * kPi); }
double rim(double d, double r) {
  const double q = 1.0 - std::min(std::max(d, 0.0) / r, 1.0);
  return std::sqrt(std::max(0.0, 1.0 - q * q));
}

constexpr double kRamusEnd = 0.115;  // u of the retromolar point
constexpr double kVB = 0.58, kVPog = 0.24, kVGn = 0.08;

struct Plate {
  const Layout* lay = nullptr;
  double body_length = 70;
  HermiteCurve top;
  std::array<double, 7> tooth_u{};  // u of the crest point under each left lower crown

  double asym_weight(double u) const {
    const double a = std::min(u, 1.0 - u) / 0.5 * kPi / 2;
    return std::sin(a) * std::sin(a);
  }
  Vector3d lower(double u) const {
    const bool left = u <= 0.5;
    const double a = (left ? u : 1.0 - u) / 0.5 * kPi / 2;
    const double t = std::pow(std::sin(a), 1.4);
    const Vector3d& go = left ? lay->go_left : lay->go_right;
    Vector3d p = go + t * body_length * lay->body_dir;
    p.x() = go.x() * std::cos(a) + lay->p.asymmetry_mm * std::sin(a) * std::sin(a);
    return p;
  }
  Vector3d upper(double u) const {
    Vector3d p = top(u);
    p.x() += lay->p.asymmetry_mm * asym_weight(u);
    return p;
  }
  Vector3d mid(double u, double v) const { return (1 - v) * lower(u) + v * upper(u); }
  // Largest principal curvature of the mid-surface at (u, v) that bends toward side `sheet`
  // of the normal n (1/mm; 0 if it bends away on both), from central differences.
  double max_curvature_toward(double u, double v, const Vector3d& n, int sheet) const {
    const double h = 1e-3;
    const double u0 = std::clamp(u, h, 1.0 - h), v0 = std::clamp(v, h, 1.0 - h);
    const Vector3d c = mid(u0, v0);
    const Vector3d pu = mid(u0 + h, v0), qu = mid(u0 - h, v0), pv = mid(u0, v0 + h), qv = mid(u0, v0 - h);
    const Vector3d xu = (pu - qu) / (2 * h), xv = (pv - qv) / (2 * h);
    const Vector3d xuu = (pu - 2 * c + qu) / (h * h), xvv = (pv - 2 * c + qv) / (h * h);
    const Vector3d xuv = (mid(u0 + h, v0 + h) - mid(u0 + h, v0 - h) - mid(u0 - h, v0 + h) +
                          mid(u0 - h, v0 - h)) / (4 * h * h);
    Eigen::Matrix2d I, II;
    I << xu.dot(xu), xu.dot(xv), xu.dot(xv), xv.dot(xv);
    // Second form with respect to the sheet's side: positive = bends toward that sheet.
    const Vector3d ns = sheet * n;
    II << xuu.dot(ns), xuv.dot(ns), xuv.dot(ns), xvv.dot(ns);
    if (std::abs(I.determinant()) < 1e-12) return 0.0;
    const Eigen::Matrix2d S = I.inverse() * II;
    const double tr = S.trace(), det = S.determinant();
    const double disc = std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
    return std::max(0.0, 0.5 * tr + disc);
  }
  // Lateral (+1) or medial (-1) surface point.
  Vector3d surface(double u, double v, int sheet) const {
    const double uu = std::min(u, 1.0 - u), um = std::abs(u - 0.5);
    // Where the anterior ramus border drops into the crest the plate twists within one grid
    // column, and the exact normal swung by ~40 degrees there: the sheets offset along it
    // notched and crossed (default resolution). The normal is taken over a span of about one
    // column (0.006 in u) everywhere, which smooths the swing (limited to the ramus, folds
    // remained on the lingual symphysis of two subjects).
    const double du = 0.006, dv = 1e-4;
    const Vector3d mu = mid(std::min(u + du, 1.0), v) - mid(std::max(u - du, 0.0), v);
    const Vector3d mv = mid(u, std::min(v + dv, 1.0)) - mid(u, std::max(v - dv, 0.0));
    const Vector3d n = mv.cross(mu).normalized();
    const Vector3d m = mid(u, v);
    const double ramus = 1.0 - smoothstep(0.085, 0.15, uu);
    double t0 = (1 - ramus) * (4.6 + 2.0 * gauss(um, 0.12)) + ramus * 2.8;
    t0 -= 1.2 * gauss(uu - 0.1, 0.02) * smoothstep(0.4, 1.0, v);  // retromolar twist
    t0 += 6.5 * (1.0 - smoothstep(0.016, 0.03, uu)) * smoothstep(0.66, 0.86, v);
    t0 -= 1.2 * gauss(uu - 0.062, 0.012) * smoothstep(0.6, 0.95, v);  // thin coronoid
    // The ramus centre, below the sigmoid notch, thins to under 0.4 mm (two 0.18 mm sheets): thinner
    // than a CT voxel (0.48 mm in-plane), as the thinnest real ramus is in places.
    const double r_thin = std::hypot((uu - 0.04) / 0.02, (v - 0.6) / 0.2);
    t0 -= (t0 - 0.18) * (1.0 - smoothstep(0.4, 1.0, r_thin));
    if (sheet > 0) t0 += lay->p.chin_prominence_mm * gauss(um, 0.05) * gauss(v - kVPog, 0.14);
    const double len = (upper(u) - lower(u)).norm();
    const double end = u <= 0.5 ? 0.0 : 1.0;
    const double dp = (m - mid(end, v)).norm();
    double tau = t0 * rim(v * len, t0) * rim((1 - v) * len, t0) * rim(dp, t0);
    // An offset surface m + t n folds where 1 - t kappa_i <= 0 for a principal curvature kappa_i
    // of the mid-surface (toward that sheet): where the plate bends or twists tightly (the
    // anterior ramus meeting the retromolar crest, the plate fanning about the gonion), the
    // sheet is brought in to a share of the local radius of curvature.
    // The curvature peaks at the contour's knots (the anterior ramus turning into the crest):
    // bounded point by point, the sheet thinned to a groove in one grid column whose sides then
    // crossed (default resolution). The bound uses the largest curvature within ±0.02 in u
    // (tapered), so the plate thins gradually around a knot.
    double kappa = max_curvature_toward(u, v, n, sheet);
    if (uu < 0.2)
      for (int k = 1; k <= 4; ++k) {
        const double w = 1.0 - (k / 5.0) * (k / 5.0);
        for (int side : {-1, 1})
          kappa = std::max(kappa, w * max_curvature_toward(u + side * 0.005 * k, v, n, sheet));
      }
    // 35 % about the ramus and retromolar region, 60 % along the body (a tighter bound there
    // grooved the chin where the arch turns).
    const double share = 0.35 + 0.25 * smoothstep(0.15, 0.25, uu);
    if (kappa > 0) tau = std::min(tau, share / kappa);
    return m + sheet * tau * n;
  }
};

Plate make_plate(const Layout& lay, const std::array<double, 7>& extra_depth) {
  Plate pl;
  pl.lay = &lay;
  const AnatomyParams& p = lay.p;
  const Vector3d rd = lay.ramus_dir;
  const Vector3d f(0, -rd.z(), rd.y());  // anterior perpendicular to the ramus line
  const double xc = 0.5 * p.bicondylar_width_mm, xk = 0.5 * p.bigonial_width_mm - 2.5;
  struct Ctl {
    double u;
    Vector3d p;
  };
  std::vector<Ctl> left;
  const Vector3d co = lay.co_left;
  auto at = [&](double x, double down, double fwd) {
    Vector3d q = co - down * rd + fwd * f;
    q.x() = x;
    return q;
  };
  left.push_back({0.0, co});
  left.push_back({0.012, at(xc - 0.5, 1.2, 6.5)});
  left.push_back({0.026, at(xc - 2.5, 8.0, 10.5)});
  left.push_back({0.042, at(0.5 * (xc + xk) - 1.0, 14.0, 17.0)});
  // Coronoid and anterior ramus border: close enough behind the retromolar crest that the
  // upper contour never runs backwards (which folded the lateral sheet) and medial of the
  // maxilla's zygomatic buttress and tuberosity (test MandibleDoesNotPenetrateTheMaxilla).
  left.push_back({0.062, at(xk - 3.0, 3.0, 24.0)});
  // Knots roughly proportional to arc length down to the retromolar point: the descent from
  // the anterior border to the crest is long, and a short u span for it sheared the plate
  // between its lower border and this contour until the sheets folded.
  left.push_back({0.076, at(xk - 5.5, 20.0, 26.0)});
  left.push_back({0.086, at(xk - 6.0, 30.0, 24.0)});
  // Alveolar crest under the left lower crowns (teeth 0..6), distal to mesial.
  std::vector<Vector3d> crest;
  const Tooth& m2 = lay.teeth.lower[6];
  crest.push_back(m2.cervix() + 1.3 * m2.md * m2.mesiodistal - Vector3d(0, 3.2 + extra_depth[6], 0));
  // The crest runs 1.2 mm below the incisors' cervix and deeper under the wide posterior crowns,
  // whose flat cervical ends tilt against the crest's rise (curve of Spee) and its rounded rim.
  const std::array<double, 7> crest_depth{1.2, 1.2, 1.4, 1.8, 2.0, 2.4, 2.4};
  for (int k = 6; k >= 0; --k)
    crest.push_back(lay.teeth.lower[k].cervix() - Vector3d(0, crest_depth[k] + extra_depth[k], 0));
  // The midline point lies on the arch, in front of the central incisors' cervices (the arch
  // is about parabolic there, z = z0 - c x^2): at their depth it pulled the contour back into
  // a V-notch that ran down the labial symphysis as a 1-1.5 mm groove.
  const Tooth& c0 = lay.teeth.lower[0];
  const Tooth& c1 = lay.teeth.lower[1];
  const double x0 = c0.cervix().x(), x1 = c1.cervix().x();
  const double arch_c = std::max(0.0, (c0.cervix().z() - c1.cervix().z()) / (x1 * x1 - x0 * x0));
  crest.push_back(Vector3d(0, c0.cervix().y() - 1.2 - extra_depth[0], c0.cervix().z() + arch_c * x0 * x0));
  std::vector<double> arc(crest.size(), 0.0);
  for (size_t i = 1; i < crest.size(); ++i) arc[i] = arc[i - 1] + (crest[i] - crest[i - 1]).norm();
  for (size_t i = 0; i < crest.size(); ++i)
    left.push_back({kRamusEnd + (0.5 - kRamusEnd) * arc[i] / arc.back(), crest[i]});
  for (int k = 0; k < 7; ++k) pl.tooth_u[k] = left[left.size() - 2 - k].u;
  for (const Ctl& c : left) pl.top.add(c.u, c.p);
  for (int i = static_cast<int>(left.size()) - 2; i >= 0; --i) {
    Vector3d q = left[i].p;
    q.x() = -q.x();
    pl.top.add(1.0 - left[i].u, q);
  }
  return pl;
}

// How far a point lies inside a crown, measured along the crown's axis from its cervical
// surface (0 outside). The crown is append_crown's superellipsoid, inflated by `margin`.
double depth_inside_crown(const Tooth& t, const Vector3d& p, double margin) {
  const Vector3d a = t.axis;
  const Vector3d m = (t.mesiodistal - t.mesiodistal.dot(a) * a).normalized();
  const Vector3d b = a.cross(m);
  const Vector3d q = p - t.center;
  const double hz = 0.5 * t.height + margin, z = q.dot(a) / hz;
  if (z >= 1.0 || z <= -1.0) return 0.0;
  const double taper = 1.0 - (1.0 - t.occlusal_taper) * 0.5 * (z + 1.0);
  const double x = std::abs(q.dot(m)) / (0.5 * t.md + margin);
  const double y = std::abs(q.dot(b)) / (0.5 * t.bl * taper + margin);
  // Ring radius s and height z satisfy s^(2/0.55) + |z|^(2/0.55) = 1; in the ring,
  // (|x|/s)^(2/0.7) + (|y|/s)^(2/0.7) = 1.
  const double s = std::pow(std::pow(x, 2 / 0.7) + std::pow(y, 2 / 0.7), 0.35);
  if (s >= 1.0) return 0.0;
  const double z_bottom = -std::pow(1.0 - std::pow(s, 2 / 0.55), 0.275);
  return z > z_bottom && z < -z_bottom ? (z - z_bottom) * hz : 0.0;
}
}  // namespace

int MandibleGrid::vertex(int i, int j, bool lateral) const {
  const bool on_rim = i == 0 || j == 0 || i == nu - 1 || j == nv - 1;
  if (lateral || on_rim) return j * nu + i;
  return nu * nv + (j - 1) * (nu - 2) + (i - 1);
}

MandibleGrid mandible_grid(int target_vertices) {
  const double bone = std::max(400.0, target_vertices - 14.0 * kCrownVertices);
  MandibleGrid g;
  g.nv = std::max(8, static_cast<int>(std::lround(std::sqrt(bone / (2 * 5.4)))));
  g.nu = static_cast<int>(std::lround(5.4 * g.nv)) | 1;
  return g;
}
int mandible_col_of(const MandibleGrid& g, double u) {
  int best = 0;
  for (int i = 1; i < g.nu; ++i)
    if (std::abs(grid_u(i / (g.nu - 1.0)) - u) < std::abs(grid_u(best / (g.nu - 1.0)) - u)) best = i;
  return best;
}
int mandible_row_of(const MandibleGrid& g, double v) {
  int best = 0;
  for (int j = 1; j < g.nv; ++j)
    if (std::abs(grid_v(j / (g.nv - 1.0)) - v) < std::abs(grid_v(best / (g.nv - 1.0)) - v)) best = j;
  return best;
}

namespace {
// The bone's vertices: the body length that meets SNB, then both sheets over the grid.
void build_mandible_bone(Plate& pl, const MandibleGrid& g, int threads, std::vector<Vector3d>& V) {
  const Layout& lay = *pl.lay;
  // SNB is met by the body length: B-point is the lateral vertex of the midline column.
  const int ib = g.nu / 2, jb = mandible_row_of(g, kVB);
  const double ub = grid_u(ib / (g.nu - 1.0)), vb = grid_v(jb / (g.nv - 1.0));
  auto snb_of = [&](double len) {
    pl.body_length = len;
    return sagittal_angle_deg(kSella - kNasion, pl.surface(ub, vb, 1) - kNasion);
  };
  double l0 = 60, l1 = 80, f0 = snb_of(l0) - lay.p.snb_deg, f1 = snb_of(l1) - lay.p.snb_deg;
  for (int it = 0; it < 40 && std::abs(f1) > 1e-9; ++it) {
    const double l2 = l1 - f1 * (l1 - l0) / (f1 - f0);
    l0 = l1;
    f0 = f1;
    l1 = l2;
    f1 = snb_of(l1) - lay.p.snb_deg;
  }
  SCULPTOR_CHECK(std::abs(f1) < 1e-6 && l1 > 30 && l1 < 140, NumericalError,
                 "generate_subject: no mandibular body length meets snb_deg={} (found {} mm)",
                 lay.p.snb_deg, l1);
  pl.body_length = l1;

  V.assign(static_cast<size_t>(g.bone_vertices()), Vector3d::Zero());
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int j = 0; j < g.nv; ++j) {
    const double v = grid_v(j / (g.nv - 1.0));
    for (int i = 0; i < g.nu; ++i) {
      const double u = grid_u(i / (g.nu - 1.0));
      V[g.vertex(i, j, true)] = pl.surface(u, v, 1);
      if (i > 0 && j > 0 && i < g.nu - 1 && j < g.nv - 1) V[g.vertex(i, j, false)] = pl.surface(u, v, -1);
    }
  }
}

void mandible_bone_faces(const MandibleGrid& g, std::vector<Eigen::Vector3i>& F) {
  F.reserve(static_cast<size_t>(4 * (g.nu - 1) * (g.nv - 1)));
  for (int sheet = 0; sheet < 2; ++sheet) {
    const bool lat = sheet == 0;
    for (int j = 0; j + 1 < g.nv; ++j)
      for (int i = 0; i + 1 < g.nu; ++i) {
        const int a = g.vertex(i, j, lat), b = g.vertex(i + 1, j, lat);
        const int c = g.vertex(i + 1, j + 1, lat), d = g.vertex(i, j + 1, lat);
        const bool diag_ac = (i < g.nu / 2) == (j < g.nv / 2);
        // Lateral normal is M_v x M_u: order a, d, c, b.
        if (diag_ac) {
          if (lat) { F.emplace_back(a, d, c); F.emplace_back(a, c, b); }
          else { F.emplace_back(a, c, d); F.emplace_back(a, b, c); }
        } else {
          if (lat) { F.emplace_back(a, d, b); F.emplace_back(b, d, c); }
          else { F.emplace_back(a, b, d); F.emplace_back(b, c, d); }
        }
      }
  }
}
}  // namespace

TriMesh build_mandible(Layout& lay, const MandibleGrid& g, int threads) {
  // The crest is built at fixed depths under the crowns' cervices; where a crown still reaches
  // into the bone (tilted or crowded crowns: 3 of seeds 1-72 at the default resolution had bone
  // vertices up to 1.7 mm inside a crown), the crest under it is lowered by that depth and the
  // plate rebuilt, at most twice.
  std::array<double, 7> extra{};
  std::vector<Vector3d> V;
  std::vector<Tooth> crowns;
  for (int round = 0;; ++round) {
    Plate pl = make_plate(lay, extra);
    build_mandible_bone(pl, g, threads, V);
    // The crest carries the asymmetry (upper()), so the lower crowns follow it: otherwise the
    // rounded crest rises into the crowns of an asymmetric subject.
    crowns = lay.teeth.lower;
    for (int k = 0; k < 14; ++k)
      crowns[k].center.x() += lay.p.asymmetry_mm * pl.asym_weight(pl.tooth_u[k % 7]);
    std::array<double, 7> depth{};
    for (int k = 0; k < 14; ++k) {
      const Tooth& t = crowns[k];
      const double reach = 0.5 * std::max({t.md, t.bl, t.height}) + 1.0;
      for (const Vector3d& p : V)
        if ((p - t.center).cwiseAbs().maxCoeff() < reach)
          depth[k % 7] = std::max(depth[k % 7], depth_inside_crown(t, p, 0.2));
    }
    if (*std::max_element(depth.begin(), depth.end()) == 0.0 || round == 2) break;
    for (int k = 0; k < 7; ++k) extra[k] += depth[k] > 0 ? depth[k] + 0.2 : 0.0;
  }
  // What is left (a lingual sheet rising behind a proclined canine does not sink with the
  // crest) is carved: each such vertex moves along the crown's axis onto the inflated crown's
  // cervical surface, 0.2 mm from the crown (moves under 1 mm).
  for (const Tooth& t : crowns) {
    const double reach = 0.5 * std::max({t.md, t.bl, t.height}) + 1.0;
    for (Vector3d& p : V)
      if ((p - t.center).cwiseAbs().maxCoeff() < reach) p -= depth_inside_crown(t, p, 0.2) * t.axis;
  }
  lay.teeth.lower = crowns;
  std::vector<Eigen::Vector3i> F;
  mandible_bone_faces(g, F);
  for (const Tooth& t : lay.teeth.lower) append_crown(t, false, kCrownRings, kCrownSegments, V, F);
  return to_mesh(V, F);
}

}  // namespace sculptor::anatomy::detail
