// Cervical vertebrae C1-C5, the hyoid and the neck of a subject for its CT scene
// (ct_synthesis.hpp: sizes and sources there).
#include <Eigen/Geometry>
#include <string>
#include <tuple>

#include "anatomy/geometry.hpp"
#include "sculptor/anatomy/ct_synthesis.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/primitives.hpp"

namespace sculptor::anatomy {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr int kProfile = 16;  // points around a tube

// A tube along a smooth curve through `points` (chord-length knots), `n` samples, its
// (vertical, horizontal) semi-axes going linearly from `from` to `to`.
TriMesh tube(const std::vector<Vector3d>& points, int n, const Vector2d& from, const Vector2d& to) {
  detail::HermiteCurve curve;
  double length = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (i > 0) length += (points[i] - points[i - 1]).norm();
    curve.add(length, points[i]);
  }
  std::vector<Vector3d> path;
  std::vector<Vector2d> scale;
  for (int i = 0; i < n; ++i) {
    const double w = static_cast<double>(i) / (n - 1);
    path.push_back(curve(w * length));
    scale.push_back((1 - w) * from + w * to);
  }
  return detail::swept_tube(path, detail::superellipse(kProfile), scale, Vector3d::UnitY());
}

// Vertical elliptic cylinder at (x, z) from y0 up to y1, semi-axes along X and Z.
TriMesh pillar(double x, double z, double y0, double y1, double semi_x, double semi_z) {
  return detail::swept_tube({{x, y0, z}, {x, y1, z}}, detail::superellipse(kProfile),
                            {{semi_z, semi_x}, {semi_z, semi_x}}, Vector3d::UnitZ());
}

// Pedicles and laminae: a U around the spinal canal (22 mm wide, 14 mm deep) from inside the
// body's back, whose posterior surface is at z = canal_front.
TriMesh neural_arch(double y, double canal_front) {
  std::vector<Vector3d> p;
  for (const auto& [x, dz] : std::initializer_list<std::pair<double, double>>{{4, 4.5},
                                                                              {10, -0.5},
                                                                              {14, -7},
                                                                              {10, -14.5},
                                                                              {0, -17},
                                                                              {-10, -14.5},
                                                                              {-14, -7},
                                                                              {-10, -0.5},
                                                                              {-4, 4.5}})
    p.emplace_back(x, y, canal_front + dz);
  return tube(p, 33, {4.0, 2.5}, {4.0, 2.5});
}

struct Level {
  double y_top, y_bottom, z_body, semi_x, semi_z;
  double canal_front() const { return z_body - semi_z; }
  double y_mid() const { return 0.5 * (y_top + y_bottom); }
};

// C2: body, dens (with a rounded tip in the atlas ring), superior articular pads under the
// atlas' lateral masses, arch, a long spinous process, short transverse processes, the inferior
// articular pillars.
TriMesh axis_vertebra(const Level& l, double z_dens, double y_dens_tip) {
  std::vector<TriMesh> parts;
  parts.push_back(pillar(0, l.z_body, l.y_bottom, l.y_top, l.semi_x, l.semi_z));
  parts.push_back(pillar(0, z_dens, l.y_top - 3, y_dens_tip - 5, 5, 5));
  parts.push_back(icosphere_mesh(2, 5.0, {0, y_dens_tip - 5, z_dens}));
  const double y = l.y_mid() + 2, c = l.canal_front();
  parts.push_back(neural_arch(y, c));
  parts.push_back(tube({{0, y, c - 15}, {0, y - 6, c - 43}}, 8, {5.0, 3.0}, {3.5, 2.5}));
  for (double s : {-1.0, 1.0}) {
    parts.push_back(pillar(s * 15, l.z_body - 2, l.y_top - 6, l.y_top, 6, 7));
    parts.push_back(tube({{s * 8, y, l.z_body - 3}, {s * 24, y - 1, l.z_body - 4.5}}, 6, {3.5, 3.5},
                         {3.0, 3.0}));
    parts.push_back(pillar(s * 15.5, c - 7, l.y_bottom - 1.5, l.y_bottom + 8, 4.5, 5.5));
  }
  return concatenate(parts);
}

// C3-C5: body, arch, spinous process, transverse processes, articular pillars (1.5 mm beyond
// the body at each end: 2 mm facet gaps over 5 mm discs).
TriMesh typical_vertebra(const Level& l) {
  std::vector<TriMesh> parts;
  parts.push_back(pillar(0, l.z_body, l.y_bottom, l.y_top, l.semi_x, l.semi_z));
  const double y = l.y_mid() + 1, c = l.canal_front();
  parts.push_back(neural_arch(y, c));
  parts.push_back(tube({{0, y, c - 15}, {0, y - 5, c - 33}}, 8, {4.0, 2.5}, {2.5, 2.0}));
  for (double s : {-1.0, 1.0}) {
    parts.push_back(tube({{s * 8, y, l.z_body - 3}, {s * 26, y - 1, l.z_body - 4.5}}, 6, {3.5, 3.5},
                         {3.0, 3.0}));
    parts.push_back(pillar(s * 15.5, c - 7, l.y_bottom - 1.5, l.y_top + 1.5, 4.5, 5.5));
  }
  return concatenate(parts);
}

// C1: a ring (anterior arch 2 mm in front of the dens, posterior arch; 42 x 45 mm on its
// centreline), lateral masses and transverse processes (~75 mm across).
TriMesh atlas(double y, double z_dens) {
  std::vector<TriMesh> parts;
  const double z_centre = z_dens + 10 - 22.5;
  std::vector<Vector3d> ring;
  std::vector<Vector2d> scale;
  for (int k = 0; k < 48; ++k) {
    const double a = 2 * detail::kPi * k / 48;
    ring.emplace_back(21 * std::sin(a), y, z_centre + 22.5 * std::cos(a));
    scale.emplace_back(4.5, 3.0);
  }
  parts.push_back(
      detail::swept_tube(ring, detail::superellipse(kProfile), scale, Vector3d::UnitY(), true));
  for (double s : {-1.0, 1.0}) {
    parts.push_back(pillar(s * 18, z_dens - 3, y - 8, y + 8, 6.5, 10));
    parts.push_back(
        tube({{s * 21, y, z_dens - 5}, {s * 37, y - 1, z_dens - 7}}, 6, {4.0, 4.0}, {3.5, 3.5}));
  }
  return concatenate(parts);
}

Vector3d landmark(const Subject& s, const std::string& name) {
  for (const VertexLandmark& l : s.skeletal)
    if (l.name == name) return landmark_position(s, l);
  throw InvalidArgument(fmt::format("cervical_spine: the subject has no landmark '{}'", name));
}

}  // namespace

CervicalSpine cervical_spine(const Subject& subject) {
  // Basion: S-Ba 45 mm, N-S-Ba 130 degrees, turned from S->N down and back in the sagittal plane.
  const Vector3d sn = subject.nasion - subject.sella;
  const double a = std::atan2(sn.y(), sn.z()) - detail::rad(130.0);
  const Vector3d basion = subject.sella + 45.0 * Vector3d(0, std::sin(a), std::cos(a));
  const double z_dens = basion.z() - 3.0, y_atlas = basion.y() - 12.0;
  CervicalSpine out;
  out.vertebrae.push_back(atlas(y_atlas, z_dens));
  const Level c2{y_atlas - 10, y_atlas - 30, z_dens - 1, 9.0, 8.0};
  out.vertebrae.push_back(axis_vertebra(c2, z_dens, y_atlas + 8));
  std::vector<Level> levels{c2};
  for (int v = 3; v <= 5; ++v) {
    const double top = levels.back().y_bottom - 5.0;  // disc
    const double lordosis = v == 3 ? 1.0 : v == 4 ? 2.5 : 4.0;
    levels.push_back({top, top - 14.0, c2.z_body + lordosis, 8.5, 7.5});
    out.vertebrae.push_back(typical_vertebra(levels.back()));
  }
  // Hyoid: body 32 mm in front of C3's anterior surface, 10 mm below the mandibular plane.
  const Vector3d me = landmark(subject, "menton");
  const Vector3d go = 0.5 * (landmark(subject, "gonion_left") + landmark(subject, "gonion_right"));
  const double z_h = levels[1].z_body + levels[1].semi_z + 32.0;
  const double y_h = me.y() + (z_h - me.z()) * (go.y() - me.y()) / (go.z() - me.z()) - 10.0;
  {
    detail::HermiteCurve curve;
    double length = 0;
    std::vector<Vector3d> points;
    for (const auto& [x, dy, dz] :
         std::initializer_list<std::tuple<double, double, double>>{{-21, 6, -30},
                                                                   {-19, 4, -20},
                                                                   {-15, 1.5, -9},
                                                                   {-8, 0, -2},
                                                                   {0, 0, 0},
                                                                   {8, 0, -2},
                                                                   {15, 1.5, -9},
                                                                   {19, 4, -20},
                                                                   {21, 6, -30}})
      points.emplace_back(x, y_h + dy, z_h + dz);
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (i > 0) length += (points[i] - points[i - 1]).norm();
      curve.add(length, points[i]);
    }
    std::vector<Vector3d> path;
    std::vector<Vector2d> scale;
    for (int i = 0; i < 41; ++i) {
      path.push_back(curve(length * i / 40.0));
      const double body =
          1.0 -
          detail::smoothstep(10.0, 16.0, std::abs(path.back().x()));  // body 10 x 5 mm, horns 5 x 4
      scale.emplace_back(2.5 + 2.5 * body, 2.0 + 0.5 * body);
    }
    out.hyoid = detail::swept_tube(path, detail::superellipse(kProfile), scale, Vector3d::UnitY());
  }
  // Neck: 112 mm wide, from 15 mm in front of the hyoid to 12 mm behind the spinous processes,
  // from 25 mm below C5 up to the atlas, then a rounded top 25 mm high.
  double z_back = 1e300;
  for (const TriMesh& v : out.vertebrae) z_back = std::min(z_back, v.V.col(2).minCoeff());
  z_back -= 12.0;
  const double z_front = z_h + 2.5 + 15.0, z_mid = 0.5 * (z_front + z_back),
               semi_z = 0.5 * (z_front - z_back);
  const double y_bottom = levels.back().y_bottom - 25.0, y_top = y_atlas + 8.0;
  std::vector<Vector3d> path{{0, y_bottom, z_mid}, {0, y_top, z_mid}};
  std::vector<Vector2d> scale{{semi_z, 56.0}, {semi_z, 56.0}};
  for (int r = 1; r <= 6; ++r) {
    const double t = 0.5 * detail::kPi * r / 7.0;
    path.emplace_back(0, y_top + 25.0 * std::sin(t), z_mid);
    scale.emplace_back(semi_z * std::cos(t), 56.0 * std::cos(t));
  }
  out.neck = detail::swept_tube(path, detail::superellipse(32), scale, Vector3d::UnitZ());
  return out;
}

}  // namespace sculptor::anatomy
