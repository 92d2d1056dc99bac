#include "sculptor/render/camera.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "sculptor/core/error.hpp"

namespace sculptor {

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

// Unit vector from the target toward the eye.
Eigen::Vector3d orbit_direction(const OrbitAngles& a) {
  const double az = a.azimuth_deg * kDegToRad, el = a.elevation_deg * kDegToRad;
  return {std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)};
}

// Up vector of an orbit camera: +Y, except looking straight down or up, where the face (+Z)
// points to the image's top.
Eigen::Vector3d orbit_up(const OrbitAngles& a) {
  if (std::abs(a.elevation_deg) < 90.0 - 1e-6) return Eigen::Vector3d::UnitY();
  return Eigen::Vector3d::UnitZ();
}

void check_box(const Eigen::AlignedBox3d& box, const char* what) {
  SCULPTOR_CHECK(!box.isEmpty() && box.min().allFinite() && box.max().allFinite(), InvalidArgument,
                 "{}: scene bounding box is empty or not finite", what);
}

void check_angles(const OrbitAngles& a, const char* what) {
  SCULPTOR_CHECK(std::isfinite(a.azimuth_deg) && std::isfinite(a.elevation_deg) &&
                     std::abs(a.elevation_deg) <= 90.0,
                 InvalidArgument,
                 "{}: azimuth {} / elevation {} deg, expected finite angles with |elevation| <= "
                 "90",
                 what, a.azimuth_deg, a.elevation_deg);
}

}  // namespace

View parse_view(std::string_view name) {
  if (name == "front") return View::Front;
  if (name == "side") return View::Side;
  if (name == "three-quarter" || name == "three_quarter" || name == "3/4") {
    return View::ThreeQuarter;
  }
  if (name == "top") return View::Top;
  throw InvalidArgument(fmt::format(
      "view '{}' is unknown, expected 'front', 'side', 'three-quarter' or 'top'", name));
}

std::string to_string(View view) {
  switch (view) {
    case View::Front:
      return "front";
    case View::Side:
      return "side";
    case View::ThreeQuarter:
      return "three-quarter";
    case View::Top:
      return "top";
  }
  return "unknown";
}

OrbitAngles orbit_angles(View view) {
  switch (view) {
    case View::Front:
      return {0.0, 0.0};
    case View::Side:
      return {-90.0, 0.0};
    case View::ThreeQuarter:
      return {-40.0, 10.0};
    case View::Top:
      return {0.0, 90.0};
  }
  throw InvalidArgument("orbit_angles: unknown View value");
}

void Camera::validate() const {
  SCULPTOR_CHECK(eye.allFinite() && target.allFinite() && up.allFinite(), InvalidArgument,
                 "Camera: eye, target and up must be finite");
  const Eigen::Vector3d forward = target - eye;
  SCULPTOR_CHECK(forward.norm() > 0.0, InvalidArgument,
                 "Camera: eye equals target ({}, {}, {}), expected distinct points", eye.x(),
                 eye.y(), eye.z());
  SCULPTOR_CHECK(forward.normalized().cross(up).norm() > 1e-9 * up.norm() && up.norm() > 0,
                 InvalidArgument, "Camera: up ({}, {}, {}) is zero or parallel to the view axis",
                 up.x(), up.y(), up.z());
  SCULPTOR_CHECK(fov_y_deg > 1.0 && fov_y_deg < 150.0, InvalidArgument,
                 "Camera.fov_y_deg is {}, expected a value in (1, 150)", fov_y_deg);
}

void FramingOptions::validate() const {
  SCULPTOR_CHECK(fov_y_deg > 1.0 && fov_y_deg < 150.0, InvalidArgument,
                 "FramingOptions.fov_y_deg is {}, expected a value in (1, 150)", fov_y_deg);
  SCULPTOR_CHECK(margin >= 0.0 && margin < 0.9, InvalidArgument,
                 "FramingOptions.margin is {}, expected a value in [0, 0.9)", margin);
}

double framing_distance(const Eigen::Ref<const Eigen::MatrixX3d>& points,
                        const Eigen::Vector3d& centre, const OrbitAngles& angles, double aspect,
                        const FramingOptions& options) {
  check_angles(angles, "framing_distance");
  options.validate();
  SCULPTOR_CHECK(std::isfinite(aspect) && aspect > 0.0, InvalidArgument,
                 "framing_distance: aspect is {}, expected a positive number", aspect);
  SCULPTOR_CHECK(points.rows() > 0 && points.allFinite() && centre.allFinite(), InvalidArgument,
                 "framing_distance: {} points, expected at least one, all finite", points.rows());
  const Eigen::Vector3d w = orbit_direction(angles);  // toward the eye
  const Eigen::Vector3d r = orbit_up(angles).cross(w).normalized();
  const Eigen::Vector3d u = w.cross(r);
  const double tan_y = std::tan(0.5 * options.fov_y_deg * kDegToRad) * (1.0 - options.margin);
  const double tan_x = tan_y * aspect;
  // A point p (relative to the centre) projects inside when |p.r| / (d - p.w) <= tan_x and
  // |p.u| / (d - p.w) <= tan_y, i.e. d >= p.w + |p.r| / tan_x and likewise for y.
  double distance = 0.0, nearest = -std::numeric_limits<double>::infinity(), radius = 0.0;
  for (Eigen::Index k = 0; k < points.rows(); ++k) {
    const Eigen::Vector3d p = points.row(k).transpose() - centre;
    const double depth = p.dot(w);
    distance = std::max(
        {distance, depth + std::abs(p.dot(r)) / tan_x, depth + std::abs(p.dot(u)) / tan_y});
    nearest = std::max(nearest, depth);
    radius = std::max(radius, p.norm());
  }
  // The eye stays in front of every point, even for a scene that is a point or a segment
  // along the view axis.
  return std::max(distance, nearest + 0.05 * radius + 1e-6);
}

double framing_distance(const Eigen::AlignedBox3d& box, const OrbitAngles& angles, double aspect,
                        const FramingOptions& options) {
  check_box(box, "framing_distance");
  Eigen::Matrix<double, 8, 3> corners;
  for (int k = 0; k < 8; ++k) {
    corners.row(k) = box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(k)).transpose();
  }
  return framing_distance(corners, box.center(), angles, aspect, options);
}

Camera orbit_camera_at(const Eigen::AlignedBox3d& box, const OrbitAngles& angles, double distance,
                       double fov_y_deg) {
  check_box(box, "orbit_camera_at");
  check_angles(angles, "orbit_camera_at");
  SCULPTOR_CHECK(std::isfinite(distance) && distance > 0.0, InvalidArgument,
                 "orbit_camera_at: distance is {}, expected a positive number", distance);
  Camera camera;
  camera.target = box.center();
  camera.eye = camera.target + distance * orbit_direction(angles);
  camera.up = orbit_up(angles);
  camera.fov_y_deg = fov_y_deg;
  camera.validate();
  return camera;
}

Camera orbit_camera(const Eigen::AlignedBox3d& box, const OrbitAngles& angles, double aspect,
                    const FramingOptions& options) {
  return orbit_camera_at(box, angles, framing_distance(box, angles, aspect, options),
                         options.fov_y_deg);
}

Camera frame_camera(const Eigen::AlignedBox3d& box, View view, double aspect,
                    const FramingOptions& options) {
  return orbit_camera(box, orbit_angles(view), aspect, options);
}

}  // namespace sculptor
