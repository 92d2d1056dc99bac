#pragma once
// Headless pictures of meshes: a deterministic software z-buffer renderer (docs/rendering.md).
//
//   RenderItem face{.mesh = face_mesh, .color = kSkinColor, .opacity = 0.35};
//   RenderItem skull{.mesh = skull_mesh, .color = kBoneColor};
//   write_png("head.png", render({skull, face}, {.view = View::ThreeQuarter}));
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/render/camera.hpp"
#include "sculptor/render/colormap.hpp"
#include "sculptor/render/image.hpp"

namespace sculptor {

inline const Eigen::Vector3d kDefaultMeshColor{0.78, 0.78, 0.80};  // neutral clay
inline const Eigen::Vector3d kBoneColor{0.90, 0.86, 0.74};         // ivory
inline const Eigen::Vector3d kSkinColor{0.90, 0.70, 0.60};         // light skin tone

// One mesh in a scene. The mesh is held by value so that an item cannot outlive its data.
struct RenderItem {
  TriMesh mesh{};
  std::string name{};                         // used in error messages and as nothing else
  Eigen::Vector3d color = kDefaultMeshColor;  // RGB in [0, 1]
  double opacity = 1.0;                       // (0, 1]; below 1 the item is translucent
  bool use_vertex_colors = false;             // interpolate mesh.colors instead of color
  // Texture (sRGB, row 0 = v 1) sampled bilinearly at the interpolated mesh.UV (per vertex,
  // or per corner through mesh.F_uv); wins over color and mesh.colors when not empty.
  Image texture{};

  // Heat map: one value per vertex, interpolated across triangles and mapped per pixel
  // (scalars win over color and mesh.colors when present).
  Eigen::VectorXd scalars{};
  Colormap colormap = Colormap::Viridis;
  std::optional<ScalarRange> scalar_range{};  // default: scalar_range_of(scalars, colormap)
  std::string scalar_label{};                 // legend caption with units, e.g. "error (mm)"
};

// Lambert + Blinn-Phong with a headlight and a key light, both directional and fixed to the
// camera so that every view is lit alike. Weights are for colours in [0, 1]; their sum may
// exceed 1 (highlights saturate).
struct Lighting {
  bool enabled = true;      // false: unlit, every pixel shows its surface colour exactly
  double ambient = 0.22;    // light that reaches every surface
  double headlight = 0.45;  // diffuse light from the camera
  double key = 0.40;        // diffuse light from key_direction
  // Toward the key light, in camera axes (x image right, y image up, z toward the viewer):
  // upper left, in front.
  Eigen::Vector3d key_direction = Eigen::Vector3d(-0.45, 0.55, 0.70);
  double specular = 0.18;              // white highlight weight (both lights)
  double shininess = 32.0;             // Blinn-Phong exponent
  double back_face_brightness = 0.80;  // inside of open surfaces, slightly darker
  void validate() const;
};

struct RenderOptions {
  int width = 800;  // pixels of the whole picture (scene, title and legend)
  int height = 800;
  View view = View::Front;
  std::optional<Camera> camera{};  // overrides view and the automatic framing
  FramingOptions framing{};        // automatic framing of the scene's bounding box
  Eigen::Vector3d background = Eigen::Vector3d::Ones();  // RGB in [0, 1]
  bool transparent_background = false;                   // alpha 0 where nothing is drawn
  int supersample = 2;         // samples per pixel side (antialiasing); 1..4, 1 = off
  int translucent_layers = 4;  // depth-peeling layers of translucent surfaces, 1..16
  // Shading normals are smooth (area-weighted over the triangles around a vertex) except
  // across edges whose dihedral angle exceeds this; 180 = smooth everywhere.
  double crease_angle_deg = 60.0;
  Lighting lighting{};
  bool draw_legend = true;  // a colour bar for the first item that has scalars
  std::string title{};      // drawn above the scene when not empty
  Eigen::Vector3d text_color = Eigen::Vector3d::Constant(-1);  // < 0: black or white,
                                                               // whichever the background needs
  int threads = 0;  // 0 = all available (OpenMP); the picture does not depend on the count
  void validate() const;
};

// The part of the picture that holds the 3D scene (the rest holds the title and the legend).
struct Viewport {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};
Viewport scene_viewport(const std::vector<RenderItem>& items, const RenderOptions& options);

// Bounding box of every item's vertices.
Eigen::AlignedBox3d scene_bounds(const std::vector<RenderItem>& items);

// Automatic framing of a scene: an orbit camera around the centre of its bounding box, as
// close as keeps every vertex inside a viewport of aspect width/height with the margin.
double scene_framing_distance(const std::vector<RenderItem>& items, const OrbitAngles& angles,
                              double aspect, const FramingOptions& options = {});
Camera frame_scene(const std::vector<RenderItem>& items, const OrbitAngles& angles, double aspect,
                   const FramingOptions& options = {});

// Throws InvalidArgument, naming the item, for a scene without triangles, a non-finite
// vertex, a face index out of range, opacity outside (0, 1], a colour outside [0, 1], missing
// vertex colours, a texture without UVs, or scalars that are not finite or whose count differs
// from the vertex count.
void validate_scene(const std::vector<RenderItem>& items);

// Opaque items are drawn first; translucent items are composited front to back over them
// (the nearest translucent_layers surfaces per sample, by depth peeling). Throws
// InvalidArgument for invalid options (RenderOptions::validate) or scene (validate_scene).
Image render(const std::vector<RenderItem>& items, const RenderOptions& options = {});

// The skull opaque in bone colour and the face over it, translucent in skin colour: the
// picture behind `sculptor render --overlay-skull`.
std::vector<RenderItem> skull_face_overlay(const TriMesh& skull, const TriMesh& face,
                                           double face_opacity = 0.35);

}  // namespace sculptor
