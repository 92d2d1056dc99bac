#pragma once
// Synthetic anatomy: a parametric generator of one subject (mandible, maxilla, face) with a
// fixed topology per part, cephalometric landmarks and measurements computed from the
// geometry (docs/anatomy.md).
//
//   auto params = sculptor::anatomy::sample_params(7, SkeletalClass::II);
//   auto subject = sculptor::anatomy::generate_subject(params);
//   auto m = sculptor::anatomy::measure(subject);   // m.anb_deg > 4
//   sculptor::anatomy::write_subject("out/subject_007", subject);
//
// Frame: the model frame of DESIGN.md §2 (mm; +X subject's left, +Y up, +Z out of the face).
// Frankfort horizontal is the plane y = 0; sella and nasion are fixed points of the frame
// (kSella, kNasion) because the cranium is not part of the meshes.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sculptor/core/mesh.hpp"
#include "sculptor/io/landmarks_io.hpp"

namespace sculptor::anatomy {

struct RealTemplates;  // anatomy/templates.hpp

// Nasion on the frame's midline, 27 mm above Frankfort horizontal.
inline const Eigen::Vector3d kNasion{0.0, 27.0, 0.0};
// Sella 70 mm behind nasion, S-N inclined 7 degrees to Frankfort horizontal (Riolo 1974).
inline const Eigen::Vector3d kSella{0.0, 27.0 - 70.0 * 0.12186934340514748,
                                    -70.0 * 0.992546151641322};
// Condylion (top of the condylar head) sits in the glenoid fossa: 3 mm below FH and 20 mm
// behind sella (Bjork: S-Ar ~35 mm at a saddle angle N-S-Ar ~123 deg puts articulare ~19 mm
// behind sella), at x = +-bicondylar_width/2.
inline constexpr double kFossaHeightMm = -3.0;
inline constexpr double kFossaBehindSellaMm = 20.0;

enum class SkeletalClass { I, II, III };
enum class Part { Mandible, Maxilla, Face };
const char* to_string(SkeletalClass cls);
const char* to_string(Part part);
// Class by ANB: I for 0..4 degrees, II above 4, III below 0 (Steiner 1953).
SkeletalClass skeletal_class_of_anb(double anb_deg);

// Soft-tissue thickness at craniometric points, mm (adult means of Stephan & Simpson 2008,
// De Greef et al. 2006).
struct SoftTissueThickness {
  double glabella = 5.5;
  double nasion = 6.0;
  double mid_philtrum = 11.0;  // over A-point
  double labrale_superius = 12.0;
  double labrale_inferius = 13.0;
  double soft_b = 11.0;  // mentolabial sulcus over B-point
  double pogonion = 11.0;
  double menton = 7.0;
  double gonion = 15.0;
  double zygion = 6.0;
  double buccal = 18.0;  // cheek over the first molars
  void validate() const;
};

// Parameters a clinician reads off a lateral cephalogram. Defaults are adult class I norms
// (sources in docs/anatomy.md); validate() gives the accepted ranges.
struct AnatomyParams {
  double sna_deg = 82.0;               // Steiner: 82 +- 3
  double snb_deg = 80.0;               // Steiner: 80 +- 3
  double gonial_angle_deg = 124.0;     // Co-Go-Me, 120..130
  double ramus_height_mm = 58.0;       // Co-Go, 55..65
  double bigonial_width_mm = 96.0;     // Go-Go, 90..100
  double bicondylar_width_mm = 110.0;  // Co-Co, 100..120
  double mandibular_plane_deg = 32.0;  // SN-GoMe, 32 +- 5
  double upper_face_height_mm = 52.0;  // N-ANS vertical, 50..55
  double upper_incisor_height_mm = 29.0;  // ANS to upper incisal edge, vertical
  double chin_prominence_mm = 3.0;     // extra symphysis bulge at pogonion, 0..8
  double arch_width_mm = 54.0;         // upper intermolar width (first-molar centres)
  double overjet_mm = 2.5;             // +2.5 +- 1 (class II larger, class III negative)
  double overbite_mm = 2.5;            // +2.5 +- 1
  double asymmetry_mm = 0.0;           // chin (menton) shift toward +X (subject's left)
  double nose_projection_mm = 17.0;    // pronasale ahead of the soft tissue below it
  SoftTissueThickness soft_tissue{};
  // Real templates only (AnatomyOptions::templates): the face's identity, ICT's identity modes
  // with weights w_k ~ N(0, face_identity_sd^2) (truncated at 2.5 sd) drawn from this seed; the
  // bones under the face move with it (soft-tissue thickness kept). 0: the template's own face.
  std::uint64_t face_identity_seed = 0;
  double face_identity_sd = 1.0;
  void validate() const;  // throws InvalidArgument naming the field and the accepted range
};

// Vertex counts per part (approximate: each part rounds to its grid). Defaults are close to
// the official SCULPTOR model (9.5k mandible, 17.5k maxilla, 10.7k face vertices).
struct AnatomyResolution {
  int mandible_vertices = 9500;
  int maxilla_vertices = 17500;
  int face_vertices = 10700;
  void validate() const;
  static AnatomyResolution coarse() { return {1800, 2600, 2200}; }
};

struct AnatomyOptions {
  AnatomyResolution resolution{};
  int threads = 0;  // 0 = all available (OpenMP); results do not depend on the count
  // Set: the subject stands on these real-anatomy meshes (anatomy/templates.hpp), their
  // topology and landmarks; the procedural generator at coarse resolution drives the skeletal
  // shape through smooth warps, and `resolution` is not used. Null: procedural meshes.
  std::shared_ptr<const RealTemplates> templates;
  void validate() const;
};

// A landmark that is a fixed vertex of one part's topology.
struct VertexLandmark {
  std::string name;
  Part part = Part::Mandible;
  int vertex = -1;
};

struct Subject {
  TriMesh mandible;  // closed, outward normals; components: bone + 14 lower crowns
  TriMesh maxilla;   // closed, outward normals; components: bone + 14 upper crowns
  TriMesh face;      // procedural: open surface, one boundary loop; real templates: closed
  std::vector<VertexLandmark> skeletal;  // 29 cephalometric points (docs/anatomy.md)
  std::vector<VertexLandmark> facial;    // 15 soft-tissue points
  Eigen::VectorXi ibug68;                // 68 face vertex ids, iBUG / Multi-PIE order
  Eigen::VectorXi condyle_left;          // mandible vertex ids of the left condylar head
  Eigen::VectorXi condyle_right;
  Eigen::Vector3d sella = kSella;
  Eigen::Vector3d nasion = kNasion;
  AnatomyParams params;
  AnatomyResolution resolution;  // the topology's vertex targets (generate_subject's options)
  std::shared_ptr<const RealTemplates> templates;  // the real templates it stands on; null: procedural
};

// Builds one subject. Deterministic; the topology depends on the resolution only (procedural) or
// on the templates (real; the face is then closed: eyes, mouth and neck capped).
Subject generate_subject(const AnatomyParams& params, const AnatomyOptions& options = {});

// UV layout of the face part (docs/appearance.md): one (u, v) in [0,1]^2 per face vertex, a
// fixed function of the face grid's azimuth (u, subject's right = 0) and elevation (v, neck =
// 0), denser in the central face. generate_subject() sets it as face.UV.
Eigen::MatrixX2d face_uv(const AnatomyResolution& resolution);
// The same layout for any face mesh in the model frame, from the direction of each point about
// the face's centre (for a registered face whose resolution is not known).
Eigen::MatrixX2d face_uv_of_points(const Eigen::MatrixX3d& points);
// The centre the face's radial graph (and so its UV layout) is built about, mm.
Eigen::Vector3d face_uv_centre();

// Position of a vertex landmark on the subject's meshes.
Eigen::Vector3d landmark_position(const Subject& subject, const VertexLandmark& landmark);
// Skeletal then facial landmarks, plus S and N, as a landmark set (model frame, mm).
io::LandmarkSet landmark_set(const Subject& subject);

// Measurements from the geometry. Angles are measured in the sagittal (YZ) projection, as on
// a lateral cephalogram; distances are 3D.
struct Measurements {
  double sna_deg = 0, snb_deg = 0, anb_deg = 0;
  double gonial_angle_left_deg = 0, gonial_angle_right_deg = 0, gonial_angle_deg = 0;  // mean
  double ramus_height_left_mm = 0, ramus_height_right_mm = 0, ramus_height_mm = 0;    // Co-Go
  double bigonial_width_mm = 0;    // MW
  double bicondylar_width_mm = 0;  // Co-Co
  double mandibular_plane_deg = 0;  // SN to Go-Me
  double lower_face_height_mm = 0;  // ANS-Me
  double total_face_height_mm = 0;  // N-Me
  double overjet_mm = 0;   // upper incisal edge ahead of the lower incisor's labial surface (z)
  double overbite_mm = 0;  // upper incisal edge below the lower incisal edge (y)
  double chin_deviation_mm = 0;  // menton x
  SkeletalClass skeletal_class = SkeletalClass::I;
};
Measurements measure(const Subject& subject);

// A realistic adult subject of the given class (seeded, deterministic).
AnatomyParams sample_params(std::uint64_t seed, SkeletalClass cls);
// Class drawn from a population mix (I 60%, II 30%, III 10%).
AnatomyParams sample_params(std::uint64_t seed);

// Writes mandible.ply, maxilla.ply, face.ply, landmarks.mrk.json, params.json,
// measurements.json (and vertex landmark ids in landmark_ids.json) into dir (created).
void write_subject(const std::filesystem::path& dir, const Subject& subject);

}  // namespace sculptor::anatomy
