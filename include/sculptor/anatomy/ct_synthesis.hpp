#pragma once
// Rendering a subject's closed meshes to a CT volume in Hounsfield units, with a ground-truth
// label volume (DESIGN.md §4, synthetic LUCY). Partial volume comes from exact per-voxel
// coverage fractions (core/voxelize.hpp); cortical vs cancellous bone and enamel vs dentine
// from the depth below each structure's surface (a Euclidean distance transform in mm); then a
// Gaussian point-spread blur and Gaussian noise.
#include <cstdint>
#include <vector>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/mesh.hpp"
#include "sculptor/core/volume.hpp"

namespace sculptor::anatomy {

// Ground-truth labels, in the order they win where structures overlap (higher wins).
enum class TissueLabel : std::uint8_t {
  Air = 0,
  SoftTissue = 1,
  Maxilla = 2,
  Mandible = 3,
  Teeth = 4
};

enum class TissueKind {
  SoftTissue,  // uniform hu_soft_tissue
  Bone,        // cortical shell of cortical_thickness_mm over cancellous bone
  Tooth,       // enamel shell of enamel_thickness_mm over dentine
};

struct CtStructure {
  TriMesh mesh;  // closed, outward normals, model frame (mm)
  TissueLabel label = TissueLabel::SoftTissue;
  TissueKind kind = TissueKind::SoftTissue;
};

struct CtSynthesisOptions {
  // LUCY's spacing (DESIGN.md §4): 0.48 x 0.48 mm in-plane, 1 mm slices; 512 x 512 in-plane.
  Eigen::Vector3d spacing_mm{0.48, 0.48, 1.0};
  Eigen::Vector3i dims{512, 512, 0};  // dims.z() = 0: as many slices as the scene needs
  double margin_mm = 10.0;            // slices added above and below the scene when dims.z() = 0
  int samples = 3;                    // partial-volume rays per voxel side (VoxelizeOptions)
  // Typical adult values (HU): air -1000, soft tissue 20-60, cancellous bone 300-700, cortical
  // bone 1200-1800, dentine ~1600, enamel 2500-3000.
  double hu_air = -1000.0;
  double hu_soft_tissue = 40.0;
  double hu_cancellous = 450.0;
  double hu_cortical = 1500.0;
  double cortical_thickness_mm = 1.5;
  double hu_dentine = 1600.0;
  double hu_enamel = 2800.0;
  double enamel_thickness_mm = 1.0;
  double psf_sigma_mm = 0.35;  // Gaussian point-spread function, per axis
  double noise_sigma_hu = 30.0;
  std::uint64_t seed = 0;  // noise; the volume is a function of (inputs, seed) only
  // Metal fillings (amalgam, clipped to the scanner's 3071 HU) as spheres, with the streak
  // artefacts they cause in their axial slices: bright rays radiating from each filling and
  // dark bands between two fillings of the same slice, both decaying with distance.
  std::vector<Eigen::Vector3d> metal_centres_mm{};
  double metal_radius_mm = 1.5;
  double streak_hu = 450.0;         // ray amplitude at the filling
  double streak_decay_mm = 15.0;    // e-folding distance of the streaks
  int streak_rays = 9;              // bright rays per filling (half-turn periodicity)
  int threads = 0;         // 0 = all (OpenMP); results do not depend on the count
  void validate() const;
};

struct SyntheticCt {
  VolumeI16 hu;     // Hounsfield units, axial (i left, j posterior, k superior)
  VolumeU8 labels;  // TissueLabel per voxel (the structure covering >= half of it, by priority)
};

SyntheticCt synthesize_ct(const std::vector<CtStructure>& structures,
                          const CtSynthesisOptions& options = {});

// The face is an OPEN surface (one boundary loop around the face, in front of the ears), so it
// cannot bound the soft tissue by itself. closed_head() closes it with a dome: rings from every
// boundary vertex to one apex on the loop's centroid line, `back_mm` behind (-Z) the face's most
// posterior point (an ellipsoidal cap: p = c + (b - c) cos t + d sin t), which makes a closed,
// outward-oriented shell whose round back part stands in for the rest of the head. Soft tissue
// then fills the space between the face and the bones; the dome is not part of the face ground truth
// (validation measures the face region only).
TriMesh closed_head(const TriMesh& face, double back_mm = 200.0);

// A subject's CT scene: the closed head (soft tissue), maxilla and mandible (bone with their
// crowns; label Maxilla / Mandible, so teeth belong to their jaw). `metal_teeth` crowns get a
// filling: their centres (1.5 mm toward the occlusal side) are returned in *metal_centres_mm.
struct SubjectCtOptions {
  int metal_teeth = 0;      // crowns with a filling, picked by seed among the 28
  std::uint64_t seed = 0;   // which crowns
};
std::vector<CtStructure> subject_ct_structures(const Subject& subject,
                                               const SubjectCtOptions& options = {},
                                               std::vector<Eigen::Vector3d>* metal_centres_mm =
                                                   nullptr);

// Distance in mm from each voxel centre inside `mask` (value != 0) to the nearest voxel centre
// outside it (0 outside); exact Euclidean, anisotropic spacing (Felzenszwalb & Huttenlocher 2012).
VolumeF inside_depth_mm(const VolumeU8& mask, int threads = 0);

}  // namespace sculptor::anatomy
