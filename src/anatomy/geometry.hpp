#pragma once
// Private helpers of the anatomy module: curves, grids and signed-distance primitives.
#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor::anatomy::detail {

using Eigen::Vector3d;
inline constexpr double kPi = 3.14159265358979323846;
inline double deg(double rad) { return rad * 180.0 / kPi; }
inline double rad(double deg) { return deg * kPi / 180.0; }
inline double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}
inline double gauss(double x, double s) { return std::exp(-(x * x) / (s * s)); }

// Cubic Hermite curve through points at increasing knots (finite-difference tangents).
struct HermiteCurve {
  std::vector<double> t;
  std::vector<Vector3d> p;
  void add(double knot, const Vector3d& point) { t.push_back(knot); p.push_back(point); }
  Vector3d operator()(double u) const;
};

// Angle in degrees between two vectors projected onto the sagittal (YZ) plane.
double sagittal_angle_deg(const Vector3d& a, const Vector3d& b);

// Lower and upper dental arches: crown placement shared by maxilla, mandible and face.
struct Tooth {
  Vector3d center;     // crown centre
  Vector3d axis;       // unit, from cervix toward the occlusal end
  Vector3d mesiodistal;  // unit, along the arch
  double md = 0, bl = 0, height = 0;  // crown sizes, mm
  // Labio-lingual thickness at the occlusal end over that at the cervix: incisors are blades
  // near their edge (about 3 mm thick 2.5 mm from it), canines less so, posterior teeth not.
  double occlusal_taper = 1.0;
  Vector3d tip() const { return center + 0.5 * height * axis; }
  Vector3d cervix() const { return center - 0.5 * height * axis; }
};
struct Dentition {
  std::vector<Tooth> upper;  // 14: left central .. left M2, then right central .. right M2
  std::vector<Tooth> lower;
};

// Everything the parts share: the subject's key points, computed before any mesh.
struct Layout {
  AnatomyParams p;
  double maxilla_shift_z = 0;  // applied to the maxilla so that SNA is met
  Vector3d co_left, co_right, go_left, go_right;
  Vector3d ramus_dir;  // sagittal unit vector Go -> Co
  Vector3d body_dir;   // sagittal unit vector Go -> Me
  Dentition teeth;
};

// Closed crown mesh (superellipsoid) appended to a mesh; rings x segments + 2 vertices.
void append_crown(const Tooth& tooth, bool upper, int rings, int segments, std::vector<Vector3d>& V,
                  std::vector<Eigen::Vector3i>& F);
Dentition make_dentition(const AnatomyParams& p, double maxilla_shift_z);

TriMesh to_mesh(const std::vector<Vector3d>& V, const std::vector<Eigen::Vector3i>& F);

// Closed tube: a closed 2-D profile swept along `path`, scaled per path point (scale[i] along
// u, v). The frame at a point: u = `up` made normal to the path's tangent, v = tangent x u. An
// open path is closed by a flat fan at each end; a loop joins its last ring to its first.
// Outward-oriented (checked by the signed volume). Throws InvalidArgument for fewer than 2 path
// points (3 for a loop) or 3 profile points, mismatched sizes, or `up` along the tangent.
TriMesh swept_tube(const std::vector<Vector3d>& path, const std::vector<Eigen::Vector2d>& profile,
                   const std::vector<Eigen::Vector2d>& scale, const Vector3d& up,
                   bool loop = false);
// n points of the unit superellipse |u|^e + |v|^e = 1, counter-clockwise (e = 2: a circle; larger
// e: a rounded rectangle).
std::vector<Eigen::Vector2d> superellipse(int n, double exponent = 2.0);

// Parts. Each returns the mesh; the landmark vertex ids are fixed functions of the resolution.
struct MandibleGrid {
  int nu = 0, nv = 0;
  int vertex(int i, int j, bool lateral) const;  // grid (i along the arch, j up), sheet
  int bone_vertices() const { return 2 * (nu - 2) * (nv - 2) + 2 * (nu + nv) - 4; }
};
MandibleGrid mandible_grid(int target_vertices);
inline constexpr int kCrownRings = 6;
inline constexpr int kCrownSegments = 12;
inline constexpr int kCrownVertices = kCrownRings * kCrownSegments + 2;

// Mandible: two sheets of a plate over (u, v) in [0,1]^2 glued at the rim.
// Solves the symphysis position so that SNB is met; fills the mandible mesh.
TriMesh build_mandible(Layout& layout, const MandibleGrid& grid, int threads);
// Mandible grid parameters of the landmarks.
int mandible_row_of(const MandibleGrid& g, double v);
int mandible_col_of(const MandibleGrid& g, double u);

struct SphereGrid {
  int rings = 0, segments = 0;  // vertices = rings * segments + 2
};
SphereGrid maxilla_grid(int target_vertices);
// 6 mm below ANS, so that the front vertex of the equator ring is A-point in every subject.
inline Vector3d maxilla_center(const AnatomyParams& p) {
  return {0, kNasion.y() - p.upper_face_height_mm - 6.0, -20};
}
inline int maxilla_a_point(const SphereGrid& g) { return 1 + (g.rings / 2) * g.segments; }
// Maxilla (star-shaped about maxilla_center(), shifted by layout.maxilla_shift_z) + crowns.
TriMesh build_maxilla(const Layout& layout, const SphereGrid& grid, int threads);
// Solves the maxilla shift so that the A-point vertex meets SNA (closed form).
void place_maxilla(Layout& layout, const SphereGrid& grid, int a_point_vertex);

struct FaceGrid {
  int n_az = 0, n_el = 0;
  double az_max = 0, el_min = 0, el_max = 0;  // radians
};
FaceGrid face_grid(int target_vertices);
Vector3d face_center();
struct FaceInputs {
  // Bony points (positions) where soft tissue thickness is prescribed.
  Vector3d nasion, glabella, a_point, prosthion, infradentale, b_point, pogonion, menton;
  Vector3d gonion_l, gonion_r, zygion_l, zygion_r, molar_l, molar_r;
  Vector3d ans, upper_incisor_edge, lower_incisor_edge;
};
TriMesh build_face(const Layout& layout, const FaceGrid& grid, const TriMesh& mandible,
                   const TriMesh& maxilla, const FaceInputs& in, int threads);

}  // namespace sculptor::anatomy::detail
