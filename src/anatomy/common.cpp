// Curves, crowns and the dental arches shared by the parts.
#include <array>

#include "anatomy/geometry.hpp"

namespace sculptor::anatomy::detail {

Vector3d HermiteCurve::operator()(double u) const {
  const int n = static_cast<int>(t.size());
  int i = 0;
  while (i < n - 2 && u > t[i + 1]) ++i;
  const double h = t[i + 1] - t[i];
  auto tangent = [&](int k) -> Vector3d {
    if (k == 0) return (p[1] - p[0]) / (t[1] - t[0]);
    if (k == n - 1) return (p[n - 1] - p[n - 2]) / (t[n - 1] - t[n - 2]);
    return (p[k + 1] - p[k - 1]) / (t[k + 1] - t[k - 1]);
  };
  const double s = std::clamp((u - t[i]) / h, 0.0, 1.0);
  const double s2 = s * s, s3 = s2 * s;
  return (2 * s3 - 3 * s2 + 1) * p[i] + (s3 - 2 * s2 + s) * h * tangent(i) +
         (-2 * s3 + 3 * s2) * p[i + 1] + (s3 - s2) * h * tangent(i + 1);
}

double sagittal_angle_deg(const Vector3d& a, const Vector3d& b) {
  const Eigen::Vector2d a2(a.z(), a.y()), b2(b.z(), b.y());
  const double c = a2.dot(b2) / (a2.norm() * b2.norm());
  return deg(std::acos(std::clamp(c, -1.0, 1.0)));
}

TriMesh to_mesh(const std::vector<Vector3d>& V, const std::vector<Eigen::Vector3i>& F) {
  TriMesh m;
  m.V.resize(static_cast<Eigen::Index>(V.size()), 3);
  for (size_t i = 0; i < V.size(); ++i) m.V.row(static_cast<Eigen::Index>(i)) = V[i].transpose();
  m.F.resize(static_cast<Eigen::Index>(F.size()), 3);
  for (size_t i = 0; i < F.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = F[i].transpose();
  return m;
}

namespace {
double spow(double x, double e) { return std::copysign(std::pow(std::abs(x), e), x); }
}  // namespace

void append_crown(const Tooth& tooth, bool upper, int rings, int segments, std::vector<Vector3d>& V,
                  std::vector<Eigen::Vector3i>& F) {
  const Vector3d a = tooth.axis;
  const Vector3d m = (tooth.mesiodistal - tooth.mesiodistal.dot(a) * a).normalized();
  const Vector3d b = a.cross(m);  // right-handed (m, b, a): outward faces below
  const int base = static_cast<int>(V.size());
  (void)upper;
  V.push_back(tooth.center - 0.5 * tooth.height * a);  // cervical pole
  for (int r = 0; r < rings; ++r) {
    const double th = kPi * (1.0 - (r + 1.0) / (rings + 1.0));  // from the cervix (pi) up
    const double z = spow(std::cos(th), 0.55);
    const double s = spow(std::sin(th), 0.55);
    const double t = 0.5 * (z + 1.0);  // 0 at the cervix, 1 at the occlusal end
    const double taper = 1.0 - (1.0 - tooth.occlusal_taper) * t;
    for (int k = 0; k < segments; ++k) {
      const double ph = 2.0 * kPi * k / segments;
      const double x = 0.5 * tooth.md * s * spow(std::cos(ph), 0.7);
      const double y = 0.5 * tooth.bl * taper * s * spow(std::sin(ph), 0.7);
      V.push_back(tooth.center + x * m + y * b + 0.5 * tooth.height * z * a);
    }
  }
  V.push_back(tooth.center + 0.5 * tooth.height * a);  // occlusal pole
  const int top = base + 1 + rings * segments;
  auto ring = [&](int r, int k) { return base + 1 + r * segments + (k % segments); };
  // Rings run from the cervix toward the tip (+a); with (m, b) counter-clockwise about a the
  // outward triangle order is (lower k, upper k+1, upper k) ...
  for (int k = 0; k < segments; ++k) F.emplace_back(base, ring(0, k + 1), ring(0, k));
  for (int r = 0; r + 1 < rings; ++r)
    for (int k = 0; k < segments; ++k) {
      F.emplace_back(ring(r, k), ring(r, k + 1), ring(r + 1, k + 1));
      F.emplace_back(ring(r, k), ring(r + 1, k + 1), ring(r + 1, k));
    }
  for (int k = 0; k < segments; ++k) F.emplace_back(top, ring(rings - 1, k), ring(rings - 1, k + 1));
}

namespace {
// Upper dental arch of a 54 mm intermolar width, incisal point at the origin (x, z).
HermiteCurve upper_arch_curve(double width_scale) {
  const std::array<std::array<double, 2>, 8> pts{{{0, 0},
                                                  {9, -1.8},
                                                  {16, -6.5},
                                                  {21, -13},
                                                  {24.5, -20},
                                                  {27, -30},
                                                  {29.5, -40},
                                                  {31, -48}}};
  HermiteCurve c;
  double len = 0;
  c.add(-1.0, Vector3d(-9 * width_scale, 0, -1.8));
  for (size_t i = 0; i < pts.size(); ++i) {
    if (i > 0) len += std::hypot((pts[i][0] - pts[i - 1][0]) * width_scale, pts[i][1] - pts[i - 1][1]);
    c.add(i == 0 ? 0.0 : len, Vector3d(pts[i][0] * width_scale, 0, pts[i][1]));
  }
  c.t[0] = -c.t[2];
  return c;
}

std::vector<Tooth> place_arch(const HermiteCurve& arch, const Vector3d& origin,
                              const std::array<double, 7>& md, const std::array<double, 7>& bl,
                              const std::array<double, 7>& height, const std::array<double, 7>& tip_y,
                              bool upper) {
  std::vector<Tooth> out;
  for (int side = 0; side < 2; ++side) {
    const double sx = side == 0 ? 1.0 : -1.0;
    // Half the midline gap: the proclined central incisors' cervical ends lean toward the
    // midline (the outward axis has an x part), so the gap must cover that lean.
    double s = 0.65;
    for (int k = 0; k < 7; ++k) {
      const double sc = s + 0.5 * md[k];
      s += md[k] + 0.35;
      Vector3d c = arch(sc);
      const Vector3d tan = (arch(sc + 0.5) - arch(sc - 0.5)).normalized();
      Tooth t;
      t.md = md[k] * 0.96;
      t.bl = bl[k];
      t.height = height[k];
      // Before, only teeth under 7.2 x 7.0 mm tapered (0.55, as the lower incisors still do), so
      // the upper central incisor was a 7 mm thick blob at its edge and the lower incisors ran
      // 1-2.6 mm into it in occlusion. The lower crowns keep their shape: the lower arch is
      // placed by its incisors' labial surface and the molars sit close to the ramus.
      t.occlusal_taper = upper ? (k < 2 ? 0.3 : (k == 2 ? 0.5 : 1.0)) : (k < 2 ? 0.55 : 1.0);
      // The arch runs from the midline distally (+x, then -z): labial/buccal is (-tan.z, 0, tan.x).
      const Vector3d outward = Vector3d(-tan.z(), 0, tan.x()).normalized();
      const double procline = rad(k < 2 ? (upper ? 16.0 : 14.0) : (k == 2 ? 7.0 : 2.0));
      Vector3d axis = (upper ? Vector3d(0, -1, 0) : Vector3d(0, 1, 0)) * std::cos(procline) +
                      outward * std::sin(procline);
      Vector3d tip(c.x() * sx, tip_y[k], c.z());
      tip += origin;
      Vector3d mesio(tan.x() * sx, 0, tan.z());
      axis.x() *= sx;
      t.axis = axis.normalized();
      t.mesiodistal = mesio.normalized();  // distal along the arch on both sides
      t.center = tip - 0.5 * t.height * t.axis;
      out.push_back(t);
    }
  }
  return out;
}
}  // namespace

// Maxilla-local incisal point before the SNA shift: z = +5 (docs/anatomy.md).
Dentition make_dentition(const AnatomyParams& p, double maxilla_shift_z) {
  const double y_uie = kNasion.y() - p.upper_face_height_mm - p.upper_incisor_height_mm;
  const double wscale = (0.5 * p.arch_width_mm) / 27.0;
  const HermiteCurve upper = upper_arch_curve(wscale);
  // The lower arch is the upper one 7 % narrower (the lower buccal cusps in the upper central
  // fossae), shifted back by the overjet. The arch widens backwards (~0.4 mm per mm at the
  // premolars and molars), so a lower arch moved forward (overjet under 1 mm, class III) would
  // put its molars buccal of, and into, the upper ones: it is narrowed by 2 % per mm (measured:
  // at overjet -3 mm, 4-13 vertices of each lower premolar and molar crown were inside the
  // upper crowns). Not for larger overjets: narrower lower molars crossed the crest there.
  const double forward = std::max(1.0 - p.overjet_mm, 0.0);
  const HermiteCurve lower = upper_arch_curve(wscale * (0.93 - 0.02 * forward));
  Dentition d;
  const std::array<double, 7> umd{8.6, 6.6, 7.6, 7.0, 6.6, 10.2, 9.2};
  const std::array<double, 7> ubl{7.0, 6.2, 8.0, 9.0, 9.0, 11.0, 10.5};
  const std::array<double, 7> uh{10.5, 9.0, 10.0, 8.5, 7.8, 7.5, 7.0};
  const std::array<double, 7> lmd{5.4, 5.9, 6.9, 7.0, 7.1, 11.2, 10.5};
  const std::array<double, 7> lbl{6.0, 6.2, 7.5, 7.5, 8.0, 10.5, 10.0};
  const std::array<double, 7> lh{9.0, 9.5, 10.5, 8.5, 8.0, 7.5, 7.0};
  // Occlusal plane: rises 8 degrees toward the back (upper tips).
  std::array<double, 7> utip{}, ltip{};
  const std::array<double, 7> depth{0, 1.5, 6, 12, 19, 28, 39};
  for (int k = 0; k < 7; ++k) {
    utip[k] = y_uie + (k == 0 ? 0.0 : 0.8 + depth[k] * std::tan(rad(8.0)));
    // Laterals overlap by 0.8 and canines by 0.35 of the overbite (they had 1 and 0.5, and the
    // lower canines ran 1.5 mm into the upper ones after an advancement).
    const double ob = k == 0   ? p.overbite_mm
                      : k == 1 ? 0.8 * p.overbite_mm
                      : k == 2 ? 0.35 * p.overbite_mm
                               : -0.15;
    ltip[k] = utip[k] + ob;
  }
  const Vector3d uorigin(0, 0, 5.0 + maxilla_shift_z);
  d.upper = place_arch(upper, uorigin, umd, ubl, uh, utip, true);
  const Vector3d lorigin(0, 0, uorigin.z() - p.overjet_mm);
  d.lower = place_arch(lower, lorigin, lmd, lbl, lh, ltip, false);
  // Overjet is clinical: from the labial surface of the lower central incisor to the upper
  // incisal edge (measure() takes it the same way), so the lower arch is moved until that holds.
  std::vector<Vector3d> crown;
  std::vector<Eigen::Vector3i> crown_faces;
  append_crown(d.lower[0], false, kCrownRings, kCrownSegments, crown, crown_faces);
  double labial = -1e300;
  for (const Vector3d& c : crown) labial = std::max(labial, c.z());
  const double shift = d.upper[0].tip().z() - p.overjet_mm - labial;
  for (Tooth& t : d.lower) t.center.z() += shift;
  return d;
}

}  // namespace sculptor::anatomy::detail
