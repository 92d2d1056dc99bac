// UV layout of the face part (docs/appearance.md). The face is a radial graph over an
// azimuth/elevation grid about face_center(), so a texel's (u, v) is a fixed function of the
// ray it lies on. The map is separable and monotone, u from the azimuth, v from the elevation,
// each a blend of a linear and a sine profile so that the central face (small |az|, the
// elevations between chin and brows) gets about twice the texels per degree of the sides and
// the neck:
//   u = 0.5 + 0.5 g(az) / g(az_max),             g(a) = (a + sin a) / 2
//   v = (h(el) - h(el_min)) / (h(el_max) - h(el_min)), h(e) = g(e - el_centre)
// u runs from the subject's right (u = 0, -X) to the left, v from the neck (0) to the
// forehead (1): the texture image (row 0 = v 1) reads like a frontal photograph.
#include <cmath>

#include "anatomy/geometry.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::anatomy {
namespace {

// Elevation of the sine profile's centre: about the nose base, so that eyes, nose and mouth
// get the dense texels.
constexpr double kElevationCentreDeg = -5.0;

double profile(double a) {
  return 0.5 * (a + std::sin(a));
}

Eigen::Vector2d uv_of_angles(const detail::FaceGrid& g, double az, double el) {
  const double ec = detail::rad(kElevationCentreDeg);
  const double u = 0.5 + 0.5 * profile(az) / profile(g.az_max);
  const double h0 = profile(g.el_min - ec), h1 = profile(g.el_max - ec);
  const double v = (profile(el - ec) - h0) / (h1 - h0);
  return {u, v};
}

}  // namespace

Eigen::MatrixX2d face_uv(const AnatomyResolution& resolution) {
  resolution.validate();
  const detail::FaceGrid g = detail::face_grid(resolution.face_vertices);
  Eigen::MatrixX2d uv(static_cast<Eigen::Index>(g.n_az) * g.n_el, 2);
  for (int j = 0; j < g.n_el; ++j)
    for (int i = 0; i < g.n_az; ++i) {
      const double az = -g.az_max + 2 * g.az_max * i / (g.n_az - 1.0);
      const double el = g.el_min + (g.el_max - g.el_min) * j / (g.n_el - 1.0);
      uv.row(j * g.n_az + i) = uv_of_angles(g, az, el).transpose();
    }
  return uv;
}

Eigen::Vector3d face_uv_centre() {
  return detail::face_center();
}

Eigen::MatrixX2d face_uv_of_points(const Eigen::MatrixX3d& points) {
  SCULPTOR_CHECK(points.allFinite(), InvalidArgument,
                 "face_uv_of_points: the {} points contain NaN or Inf", points.rows());
  // The angular range does not depend on the resolution (only the grid counts do).
  const detail::FaceGrid g = detail::face_grid(AnatomyResolution{}.face_vertices);
  const Eigen::Vector3d o = detail::face_center();
  Eigen::MatrixX2d uv(points.rows(), 2);
  for (Eigen::Index k = 0; k < points.rows(); ++k) {
    const Eigen::Vector3d q = points.row(k).transpose() - o;
    const double az = std::atan2(q.x(), q.z()), el = std::atan2(q.y(), std::hypot(q.x(), q.z()));
    uv.row(k) =
        uv_of_angles(g, std::clamp(az, -g.az_max, g.az_max), std::clamp(el, g.el_min, g.el_max))
            .transpose();
  }
  return uv;
}

}  // namespace sculptor::anatomy
