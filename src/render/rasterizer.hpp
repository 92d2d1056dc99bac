#pragma once
// Private to render/: a deterministic scan-converter for triangles in camera space.
//
// Vertices are snapped to 1/256 pixel and edge functions are evaluated in 64-bit integers,
// with a top-left style tie rule, so that a pixel centre on an edge shared by two triangles
// is covered by exactly one of them (no cracks, no doubly blended seams in translucent
// surfaces) and the result never depends on rounding order.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace sculptor::detail {

// Camera coordinates: x to the image's right, y up, z the distance along the view axis.
struct RasterFrame {
  int width = 0;     // samples
  int height = 0;    // samples
  double focal = 0;  // samples per unit of x/z
  double near = 0;   // z below which geometry is clipped away
};

// A triangle ready for scan conversion: screen positions in 1/256 sample units, 1/z and the
// barycentric coordinates (in the original triangle) of its three corners. Clipping can
// split one input triangle into several of these.
struct ScreenTriangle {
  std::array<std::int64_t, 3> x, y;
  std::array<float, 3> inv_z;
  std::array<std::array<float, 3>, 3> bary;  // bary[k] = corner k in the source triangle
  int face = 0;                              // caller's triangle index
  bool remapped = false;                     // false: bary is the identity (skip the remapping)
  int x_min = 0, x_max = -1, y_min = 0, y_max = -1;  // covered sample range, inclusive
};

// Clips the camera-space triangle p against the near plane and a guard band around the image,
// projects it, and appends the resulting screen triangles (none when it is off-screen or has
// zero area). Both windings are kept: meshes may be open surfaces seen from behind.
void setup_triangle(const RasterFrame& frame, const std::array<Eigen::Vector3d, 3>& p, int face,
                    std::vector<ScreenTriangle>& out);

// Calls fragment(x, y, depth, b0, b1, b2) for every sample centre (x + 0.5, y + 0.5) of rows
// [row_begin, row_end) inside the triangle; depth is the camera z, b the perspective-correct
// barycentric coordinates in the source triangle.
template <class Fragment>
void rasterize(const ScreenTriangle& t, int row_begin, int row_end, Fragment&& fragment) {
  const int y0 = std::max(t.y_min, row_begin), y1 = std::min(t.y_max, row_end - 1);
  if (y0 > y1 || t.x_min > t.x_max) return;
  // Edge k runs from corner k+1 to corner k+2; its function is the weight of corner k.
  std::int64_t step_x[3], step_y[3], row_value[3], bias[3];
  const std::int64_t px0 = std::int64_t(t.x_min) * 256 + 128, py0 = std::int64_t(y0) * 256 + 128;
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    const std::int64_t dx = t.x[b] - t.x[a], dy = t.y[b] - t.y[a];
    // Pixel centres exactly on an edge belong to one side only: an edge and its reverse
    // (the same edge seen from the neighbouring triangle) never both include it.
    const bool owns_ties = dy > 0 || (dy == 0 && dx < 0);
    bias[k] = owns_ties ? 0 : 1;
    step_x[k] = -dy * 256;
    step_y[k] = dx * 256;
    row_value[k] = dx * (py0 - t.y[a]) - dy * (px0 - t.x[a]) - bias[k];
  }
  const std::int64_t area =
      (t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
  const double scale = 1.0 / double(area);
  for (int y = y0; y <= y1; ++y) {
    std::int64_t w0 = row_value[0], w1 = row_value[1], w2 = row_value[2];
    for (int x = t.x_min; x <= t.x_max; ++x) {
      if ((w0 | w1 | w2) >= 0) {
        // Screen-space weights times 1/z: their sum is 1/z at the sample.
        const double l0 = double(w0 + bias[0]) * scale * t.inv_z[0];
        const double l1 = double(w1 + bias[1]) * scale * t.inv_z[1];
        const double l2 = double(w2 + bias[2]) * scale * t.inv_z[2];
        const double s = l0 + l1 + l2;
        if (s > 0.0) {
          const double inv_s = 1.0 / s;
          const double q0 = l0 * inv_s, q1 = l1 * inv_s, q2 = l2 * inv_s;
          if (!t.remapped) {
            fragment(x, y, static_cast<float>(inv_s), static_cast<float>(q0),
                     static_cast<float>(q1), static_cast<float>(q2));
          } else {
            float b[3];
            for (int c = 0; c < 3; ++c) {
              b[c] = static_cast<float>(q0 * t.bary[0][c] + q1 * t.bary[1][c] + q2 * t.bary[2][c]);
            }
            fragment(x, y, static_cast<float>(inv_s), b[0], b[1], b[2]);
          }
        }
      }
      w0 += step_x[0];
      w1 += step_x[1];
      w2 += step_x[2];
    }
    for (int k = 0; k < 3; ++k) row_value[k] += step_y[k];
  }
}

}  // namespace sculptor::detail
