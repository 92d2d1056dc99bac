#pragma once
// Builds the real-anatomy templates (anatomy/templates.hpp) from the public data in
// ../shared/data (issue #16, docs/plans/real-templates.md):
//   face      ICT-FaceKit skin, cm -> mm, eyes, mouth and neck closed      (face_template.cpp)
//   mandible  ArtiSynth dynjaw jaw.obj: repaired, bite closed, crowns split (mandible_template.cpp)
//   maxilla   ArtiSynth dynjaw maxilla.obj: the SCULPTOR extent, sheets closed by voxels, teeth
//             kept as closed crowns                                         (maxilla_template.cpp)
// The Badin subject (face, jaw, maxilla, UBC meshes) is never read here: it is the validation case.
//
//   const auto root = sculptor::templates::find_data_root();   // empty when absent
//   if (!root.empty()) auto t = sculptor::templates::build_real_templates(root);
#include <filesystem>
#include <memory>

#include <Eigen/Core>

#include "sculptor/anatomy/soft_tissue.hpp"
#include "sculptor/anatomy/templates.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::templates {

// The public data root: $SCULPTOR_DATA_DIR when set, else ../shared/data relative to the
// working directory when it holds ict-facekit/ and skull/artisynth/dynjaw/, else the asset
// cache (assets::assets_dir()) when `sculptor assets fetch` put both there; else empty.
std::filesystem::path find_data_root();

// ---- face (ICT-FaceKit) -------------------------------------------------------------------
struct FaceTemplateOptions {
  double mouth_recess_mm = 3.0;   // the mouth patch's centre lies this far behind its loop: in front of the incisors
  bool identity = true;           // carry ICT's 100 identity modes
  bool expressions = true;        // carry ICT's 53 expressions
};
// From DIR = <root>/ict-facekit. The mesh is in ICT's own axes (+Y up, +Z forward, already
// those of the model frame), in mm, not yet placed over the bones (build_real_templates does).
anatomy::FaceTemplate build_face_template(const std::filesystem::path& ict_dir,
                                          const FaceTemplateOptions& options = {});

// ---- bones (ArtiSynth dynjaw) -------------------------------------------------------------
struct BoneTemplateOptions {
  double voxel_mm = 0.5;  // grid of the voxel steps (crown split, sheet closing)
  int threads = 0;        // 0 = all (OpenMP)
};
// From DIR = <root>/skull/artisynth/dynjaw. Both bones come in dynjaw's coordinates turned to
// the model's axes, (X, Y, Z) = (x, z, -y), mm, with no other move, so that the two stay where
// the CT put them relative to each other (build_real_templates places them together).
// What the mandible build did (for reports and tests): the closing rotation applied to jaw.obj
// (in the model's axes) about `pivot`, the midpoint of the two condyle tops.
struct MandibleBuildInfo {
  double bite_angle_deg = 0;      // closing rotation about the condyle axis, in all
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
  double bite_clearance_mm = 0;   // lower crowns to upper teeth after it (< 0: penetration)
  int crowns = 0;                 // crown components after the bone
  // The graft of the procedural mean's upper rami (dynjaw's rami end in a cut): jaw.obj is kept
  // below graft_cut_y_mm (left, right; model Y in jaw.obj's own frame, before the rotation);
  // the procedural bone's scale onto it; jaw.obj's vertices at the cut to the graft's surface.
  double graft_cut_y_mm[2] = {0, 0};
  double graft_scale = 1;
  double graft_rim_gap_mean_mm = 0;
  double graft_rim_gap_max_mm = 0;
};
// A dynjaw mesh (DIR/jaw.obj, DIR/maxilla.obj) in the model's axes: (X, Y, Z) = (x, z, -y), mm
// (dynjaw: +x the subject's left, +z up, the face toward -y). Throws IoError naming a missing
// file, FormatError for one without triangles.
TriMesh read_dynjaw_mesh(const std::filesystem::path& path);

anatomy::BoneTemplate build_mandible_template(const std::filesystem::path& dynjaw_dir,
                                              const BoneTemplateOptions& options = {},
                                              MandibleBuildInfo* info = nullptr);
anatomy::BoneTemplate build_maxilla_template(const std::filesystem::path& dynjaw_dir,
                                             const BoneTemplateOptions& options = {});

// ---- all together -------------------------------------------------------------------------
// The steps of build_real_templates, exposed for tests: both bones moved by one rigid map onto
// the procedural mean subject's maxilla landmarks (its frame: FH y = 0, nasion (0, 27, 0));
// the face by a similarity onto its 15 facial landmarks (identity and expression offsets turned
// and scaled with it).
void place_bones(anatomy::RealTemplates& templates);
// Each bone warped (thin plate) so that its landmarks sit where the procedural mean subject's
// are: the template then measures as AnatomyParams{} asks, with the real bone's detail between.
void conform_bones(anatomy::RealTemplates& templates);
void place_face(anatomy::RealTemplates& templates);

// Step B: the face over the placed bones. A similarity (7) and ICT's identity weights (ridge
// towards 0, in sd units) fitted in a few linearised rounds so that the depth along the bone
// normal at the T-Table points (anatomy/soft_tissue.hpp) is the T23 pooled mean (weighted by
// 1 / SD); then the skin pushed out wherever bone is nearer than clearance_mm or outside.
struct SoftTissueFitOptions {
  int rounds = 4;
  double identity_ridge = 1.0;
  double max_depth_mm = 60.0;  // longer lines ran through a cavity: not a depth
  double pose_ridge = 1.0;  // scales the pose priors (1 deg of rotation, 2 % of scale, 10 mm)
  double clearance_mm = 1.0;  // bone outside the skin is pushed this far inside it
  double push_radius_mm = 10.0;  // Gaussian width of the push-out
};
struct SoftTissueFitReport {
  struct Point {
    std::string label;
    double measured_mm = 0, table_mean_mm = 0, table_sd_mm = 0;
    bool hit = false;
  };
  std::vector<Point> points;
  int within_one_sd = 0;
  double scale = 1.0;
  Eigen::VectorXd identity_weights;
  int bone_vertices_pushed = 0;
  int crossings_separated = 0;  // self-intersecting skin triangle pairs pulled apart at the end
  int crossings_left = 0;
};
SoftTissueFitReport fit_face_over_bones(anatomy::RealTemplates& templates,
                                        const std::vector<anatomy::ThicknessNorm>& norms,
                                        const SoftTissueFitOptions& options = {});

struct RealTemplateOptions {
  FaceTemplateOptions face{};
  BoneTemplateOptions bones{};
  SoftTissueFitOptions soft_tissue{};
};

// Face + bones, the bones placed in the model frame (one rigid move of both onto the
// procedural mean subject's landmarks), the face fitted over them (soft-tissue norms).
anatomy::RealTemplates build_real_templates(const std::filesystem::path& data_root,
                                            const RealTemplateOptions& options = {});

// ---- cache ---------------------------------------------------------------------------------
// One .npz holding everything (meshes, landmarks, ICT's modes as float32, sources as JSON);
// written atomically. load_real_templates throws FormatError naming the file and the field.
void save_real_templates(const std::filesystem::path& path, const anatomy::RealTemplates& templates);
anatomy::RealTemplates load_real_templates(const std::filesystem::path& path);
// What build_real_templates makes, numbered: caches of other versions are rebuilt.
int real_templates_version();
// cache_dir() / real_templates_v<version>.npz
std::filesystem::path real_templates_cache_path();
// The cached templates when they were built from the same source files (SHA-256), else built
// from data_root and cached (logged: a build takes seconds).
std::shared_ptr<const anatomy::RealTemplates> load_or_build_real_templates(const std::filesystem::path& data_root,
                                                                          const RealTemplateOptions& options = {});
// SHA-256 of a file's bytes (core/file.hpp).
using sculptor::sha256_of_file;

}  // namespace sculptor::templates
