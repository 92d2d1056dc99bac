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

// Ground-truth labels, in the order they win where structures overlap (higher wins). 5 is
// left out: it is volume::CtLabel::Removed.
enum class TissueLabel : std::uint8_t {
  Air = 0,
  SoftTissue = 1,
  Maxilla = 2,
  Mandible = 3,
  Teeth = 4,
  OtherBone = 6,  // bone that is neither jaw: cervical vertebrae, hyoid
  Object = 7      // not the patient: head rest, table
};

enum class TissueKind {
  SoftTissue,  // uniform hu_soft_tissue
  Bone,        // cortical shell of cortical_thickness_mm over cancellous bone
  Tooth,       // enamel shell of enamel_thickness_mm over dentine
  Uniform,     // uniform CtStructure::hu (plastic, carbon fibre)
};

struct CtStructure {
  TriMesh mesh;  // closed, outward normals, model frame (mm)
  TissueLabel label = TissueLabel::SoftTissue;
  TissueKind kind = TissueKind::SoftTissue;
  double hu = 0.0;  // TissueKind::Uniform only
  // The mesh's connected components may overlap (a vertebra built from body, arch and
  // processes): a voxel is as covered as its most covering component (their union), where the
  // even-odd rule would cancel the overlaps.
  bool union_of_components = false;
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
// (validation measures the face region only). A face with no boundary (the real templates' closed
// head) comes back unchanged.
TriMesh closed_head(const TriMesh& face, double back_mm = 200.0);

// Cervical vertebrae C1-C5 and the hyoid of a subject, placed from its skull and mandible
// (model frame, mm), and the neck of soft tissue around them. Basion from sella: S-Ba 45 mm at
// N-S-Ba 130 degrees (Bjork 1955); the dens 4 mm below basion, the atlas' anterior arch in
// front of it; body sizes of adult C2-C5 (Panjabi et al. 1991: C3-C5 bodies ~17 mm wide,
// ~15 mm deep, ~14 mm tall; canal ~22 x 14 mm; discs 5 mm), a slight lordosis; the hyoid body
// 32 mm in front of C3 and 10 mm below the mandibular plane (the line Go-Me) there, its greater
// horns rising backward. Each vertebra is one mesh of overlapping closed parts (CtStructure::
// union_of_components); the hyoid and the neck are single closed tubes.
struct CervicalSpine {
  std::vector<TriMesh> vertebrae;  // C1 .. C5
  TriMesh hyoid;
  TriMesh neck;  // elliptic cylinder with a rounded top, around the column and the hyoid
};
CervicalSpine cervical_spine(const Subject& subject);

// A head rest and the table under it, behind (-Z) a supine patient. The rest is a curved shell
// about an axis along +Y (the body axis) that touches the soft tissue of the scene on its
// midline, `contact_mm` into it (the head lies on it); the table is a flat slab `table_gap_mm`
// behind the rest, wider and longer than the head so that the field of view cuts it, and
// symmetric about the scene's centre in X and Y (a grid centred on the scene keeps its slices).
struct HeadRestOptions {
  double radius_mm = 80.0;       // inner radius of the rest's arc
  double half_angle_deg = 65.0;  // the arc's half-opening about -Z
  double length_mm = 140.0;      // along +Y, centred on the contact
  double thickness_mm = 6.0;
  double contact_mm = 1.0;  // how deep the soft tissue lies in the rest
  double rest_hu = 150.0;   // PMMA / polycarbonate ~100-150 HU
  double table_hu = 300.0;  // carbon-fibre couch top
  double table_thickness_mm = 12.0;
  double table_gap_mm = 5.0;
  double table_half_width_mm = 250.0;
  double table_overhang_mm = 40.0;  // beyond the scene's extent along +Y, each end
  void validate() const;
};
struct HeadRest {
  TriMesh rest, table;
};
// `scene`: its SoftTissue structures are what lies on the rest; all of it sets the table's length.
HeadRest head_rest(const std::vector<CtStructure>& scene, const HeadRestOptions& options = {});

// A subject's CT scene: the closed head (soft tissue), maxilla and mandible (bone with their
// crowns; label Maxilla / Mandible, so teeth belong to their jaw). `metal_teeth` crowns get a
// filling: their centres (1.5 mm toward the occlusal side) are returned in *metal_centres_mm.
// Optional, off by default: the cervical spine and hyoid (label OtherBone, in a neck of soft
// tissue; the head's dome then reaches 30 mm behind the spinous processes, as it does behind the
// condyles without them) and a head rest with its table (label Object, TissueKind::Uniform).
struct SubjectCtOptions {
  int metal_teeth = 0;      // crowns with a filling, picked by seed among the 28
  std::uint64_t seed = 0;   // which crowns
  bool cervical_spine = false;
  bool head_rest = false;
  HeadRestOptions head_rest_options{};
};
std::vector<CtStructure> subject_ct_structures(const Subject& subject,
                                               const SubjectCtOptions& options = {},
                                               std::vector<Eigen::Vector3d>* metal_centres_mm =
                                                   nullptr);

// Distance in mm from each voxel centre inside `mask` (value != 0) to the nearest voxel centre
// outside it (0 outside); exact Euclidean, anisotropic spacing (Felzenszwalb & Huttenlocher 2012).
VolumeF inside_depth_mm(const VolumeU8& mask, int threads = 0);

}  // namespace sculptor::anatomy
