#pragma once
// Real-anatomy templates (issue #16): plain data that the synthetic generator can stand on
// instead of its procedural meshes. Built from ../shared/data by the `templates` module
// (sculptor/templates/real_templates.hpp); anatomy only holds the data.
//
// Frame: the model frame of DESIGN.md §2 (mm; +X subject's left, +Y up, +Z out of the face;
// Frankfort horizontal y = 0, nasion (0, 27, 0)).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/mesh.hpp"

namespace sculptor::anatomy {

enum class TemplateKind { Procedural, Real };
const char* to_string(TemplateKind kind);

// One source file a template was made from, for the provenance of what is built on it.
struct TemplateSource {
  std::string path;     // as read (relative to the data root)
  std::string sha256;   // of the file's bytes
  std::string licence;  // the licence's name and the notice it asks to keep
};

// The ICT-FaceKit skin made into a closed head surface.
struct FaceTemplate {
  // Closed 2-manifold: ICT's face, head and neck skin (its first `skin_vertices` vertices, in
  // ICT's order) followed by the patches that close the eyes, the mouth and the neck.
  // UV + F_uv: ICT's per-corner layout (tiles repacked into [0,1]^2), patch corners included.
  TriMesh mesh;
  int skin_vertices = 0;                   // vertices 0..skin_vertices-1 are ICT's skin
  Eigen::VectorXi ibug68;                  // 68 vertex ids, iBUG / Multi-PIE order
  std::vector<VertexLandmark> facial;      // the 15 soft-tissue points of Subject::facial
  // ICT's identity modes and expressions as per-vertex offsets of `mesh` (patch vertices
  // follow their loop), model frame, mm.
  std::vector<Eigen::MatrixX3d> identity;     // 1 sd each, not orthogonal (ICT's own modes)
  std::vector<Eigen::MatrixX3d> expressions;  // ARKit order
  std::vector<std::string> expression_names;
};

// Real bones (ArtiSynth dynjaw, a 35-year-old male's cone-beam CT) made into closed meshes
// with separate crowns, in the model frame.
struct BoneTemplate {
  TriMesh mesh;                           // closed, outward; component 0 = bone, then crowns
  std::vector<VertexLandmark> skeletal;   // this bone's Subject::skeletal points (same names)
  Eigen::VectorXi condyle_left;           // mandible only: vertex ids of the condylar heads
  Eigen::VectorXi condyle_right;
};

struct RealTemplates {
  FaceTemplate face;
  BoneTemplate mandible;
  BoneTemplate maxilla;
  std::vector<TemplateSource> sources;
};

// Skin pushed out wherever bone lies outside the closed skin surface: a smooth Gaussian field
// (sigma_mm) through the needed moves (the bone's distance outside plus clearance_mm, along the
// skin normal, the largest per 2 mm cell of skin), a few rounds. Returns the bone vertices that
// were outside, summed over the rounds (0: nothing to do). Bone vertices farther than probe_mm
// from the skin (in or out) are not tested: fast where the skin is known to be near right.
struct SkinPushOptions {
  double clearance_mm = 1.0;
  double sigma_mm = 10.0;
  double probe_mm = 3.0;
  int rounds = 6;
};
int push_skin_over_bones(TriMesh& skin, const std::vector<const TriMesh*>& bones, const SkinPushOptions& options = {});

// A subject's own meshes and landmarks as templates (the procedural generator's output seen
// through the real-template path: tests, and the fallback when no real data is found).
RealTemplates templates_of(const Subject& subject);
// The templates as a subject (meshes, landmarks, condyle sets; params and resolution default):
// the mean subject of the real path, and what the T-Table fit measures on.
Subject subject_of(const RealTemplates& templates);

}  // namespace sculptor::anatomy
