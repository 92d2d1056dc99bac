#include "rasterizer.hpp"

#include <cmath>

namespace sculptor::detail {

namespace {

struct ClipVertex {
  Eigen::Vector3d p;
  Eigen::Vector3d bary;
};

// Half-space a.p + d >= 0 in camera coordinates.
struct Plane {
  Eigen::Vector3d a;
  double d;
  double distance(const Eigen::Vector3d& p) const { return a.dot(p) + d; }
};

// Sutherland-Hodgman against one plane; a triangle clipped by five planes has at most 8 corners.
int clip_polygon(const ClipVertex* in, int n, const Plane& plane, ClipVertex* out) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const ClipVertex& a = in[i];
    const ClipVertex& b = in[(i + 1) % n];
    const double da = plane.distance(a.p), db = plane.distance(b.p);
    if (da >= 0) out[m++] = a;
    if ((da >= 0) != (db >= 0)) {
      const double t = da / (da - db);
      out[m++] = {a.p + t * (b.p - a.p), a.bary + t * (b.bary - a.bary)};
    }
  }
  return m;
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) {
  const std::int64_t q = a / b;
  return (a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q;
}

void emit(const RasterFrame& frame, const ClipVertex* v, bool remapped, int face,
          std::vector<ScreenTriangle>& out) {
  ScreenTriangle t;
  t.face = face;
  t.remapped = remapped;
  for (int k = 0; k < 3; ++k) {
    const double inv_z = 1.0 / v[k].p.z();
    const double sx = 0.5 * frame.width + frame.focal * v[k].p.x() * inv_z;
    const double sy = 0.5 * frame.height - frame.focal * v[k].p.y() * inv_z;
    t.x[k] = std::llround(sx * 256.0);
    t.y[k] = std::llround(sy * 256.0);
    t.inv_z[k] = static_cast<float>(inv_z);
    for (int c = 0; c < 3; ++c) t.bary[k][c] = static_cast<float>(v[k].bary[c]);
  }
  const std::int64_t area =
      (t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
  if (area == 0) return;
  if (area < 0) {
    std::swap(t.x[1], t.x[2]);
    std::swap(t.y[1], t.y[2]);
    std::swap(t.inv_z[1], t.inv_z[2]);
    std::swap(t.bary[1], t.bary[2]);
    t.remapped = true;  // corners 1 and 2 traded places
  }
  const std::int64_t x_lo = std::min({t.x[0], t.x[1], t.x[2]});
  const std::int64_t x_hi = std::max({t.x[0], t.x[1], t.x[2]});
  const std::int64_t y_lo = std::min({t.y[0], t.y[1], t.y[2]});
  const std::int64_t y_hi = std::max({t.y[0], t.y[1], t.y[2]});
  // Sample centres lie at i * 256 + 128.
  t.x_min = static_cast<int>(std::max<std::int64_t>(0, -floor_div(-(x_lo - 128), 256)));
  t.x_max = static_cast<int>(std::min<std::int64_t>(frame.width - 1, floor_div(x_hi - 128, 256)));
  t.y_min = static_cast<int>(std::max<std::int64_t>(0, -floor_div(-(y_lo - 128), 256)));
  t.y_max = static_cast<int>(std::min<std::int64_t>(frame.height - 1, floor_div(y_hi - 128, 256)));
  if (t.x_min > t.x_max || t.y_min > t.y_max) return;
  out.push_back(t);
}

}  // namespace

void setup_triangle(const RasterFrame& frame, const std::array<Eigen::Vector3d, 3>& p, int face,
                    std::vector<ScreenTriangle>& out) {
  // The guard band keeps projected coordinates small enough for exact 64-bit edge functions.
  const double guard = 2.0 * std::max(frame.width, frame.height);
  const double gx = guard + 0.5 * frame.width, gy = guard + 0.5 * frame.height;
  const Plane planes[5] = {
      {{0, 0, 1}, -frame.near},  {{frame.focal, 0, gx}, 0},  {{-frame.focal, 0, gx}, 0},
      {{0, frame.focal, gy}, 0}, {{0, -frame.focal, gy}, 0},
  };
  bool inside_all = true;
  for (const Plane& plane : planes) {
    int outside = 0;
    for (int k = 0; k < 3; ++k) outside += plane.distance(p[k]) < 0 ? 1 : 0;
    if (outside == 3) return;
    if (outside > 0) inside_all = false;
  }
  ClipVertex poly[2][16];
  for (int k = 0; k < 3; ++k) poly[0][k] = {p[k], Eigen::Vector3d::Unit(k)};
  if (inside_all) {
    emit(frame, poly[0], false, face, out);
    return;
  }
  int n = 3, cur = 0;
  for (const Plane& plane : planes) {
    n = clip_polygon(poly[cur], n, plane, poly[1 - cur]);
    cur = 1 - cur;
    if (n < 3) return;
  }
  for (int k = 1; k + 1 < n; ++k) {
    const ClipVertex tri[3] = {poly[cur][0], poly[cur][k], poly[cur][k + 1]};
    emit(frame, tri, true, face, out);
  }
}

}  // namespace sculptor::detail
