#pragma once
// Perspective cameras that frame a scene automatically.
//
// Model frame (DESIGN.md §2): +X is the subject's left, +Y up, +Z out of the face. A camera
// orbits the scene centre: azimuth 0 looks at the face from +Z; negative azimuths move the
// camera toward the subject's right (-X).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <string_view>

namespace sculptor {

enum class View {
  Front,         // camera on +Z looking toward -Z: the subject's left (+X) is on the image's right
  Side,          // camera on -X (the subject's right profile): the face points to the image's right
  ThreeQuarter,  // azimuth -40 deg (between Front and Side), elevation 10 deg
  Top,           // camera on +Y looking down: the face points to the image's top
};

// "front" | "side" | "three-quarter" (also "three_quarter", "3/4") | "top".
View parse_view(std::string_view name);
std::string to_string(View view);

// Azimuth and elevation (degrees) of a named view, in the orbit convention above.
struct OrbitAngles {
  double azimuth_deg = 0.0;
  double elevation_deg = 0.0;
};
OrbitAngles orbit_angles(View view);

struct Camera {
  Eigen::Vector3d eye = Eigen::Vector3d(0, 0, 1);  // mm, model frame
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();  // need not be orthogonal to the view axis
  double fov_y_deg = 30.0;                        // vertical field of view

  // Throws InvalidArgument for non-finite vectors, eye == target, an up vector parallel to
  // the view axis or a field of view outside (1, 150) degrees.
  void validate() const;
};

struct FramingOptions {
  double fov_y_deg = 30.0;  // moderate perspective: a head at ~2.3x its size in distance
  double margin = 0.08;     // fraction of the image half-size kept free around the scene
  void validate() const;
};

// A camera at (azimuth, elevation) around the centre of `box` whose distance is the smallest
// that keeps all eight corners of the box inside an image of aspect width/height, with the
// margin of `options`.
Camera orbit_camera(const Eigen::AlignedBox3d& box, const OrbitAngles& angles, double aspect,
                    const FramingOptions& options = {});
Camera frame_camera(const Eigen::AlignedBox3d& box, View view, double aspect,
                    const FramingOptions& options = {});

// Distance from the box centre that orbit_camera would choose (used to share one distance
// between the frames of a turntable so that the subject keeps its size).
double framing_distance(const Eigen::AlignedBox3d& box, const OrbitAngles& angles, double aspect,
                        const FramingOptions& options = {});
// The same for a point set (rows, mm) seen around `centre`: the smallest distance that keeps
// every point inside. Tighter than the bounding box where the box's corners are empty.
double framing_distance(const Eigen::Ref<const Eigen::MatrixX3d>& points,
                        const Eigen::Vector3d& centre, const OrbitAngles& angles, double aspect,
                        const FramingOptions& options = {});

// The orbit camera at a given distance from the box centre.
Camera orbit_camera_at(const Eigen::AlignedBox3d& box, const OrbitAngles& angles, double distance,
                       double fov_y_deg);

}  // namespace sculptor
