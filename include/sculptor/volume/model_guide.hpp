#pragma once
// The model as a guide for a CT's segmentation (issue #14 §4-6): the model's skull (shape space
// + rigid placement, fit_to_surfaces) is fitted to the segmented bone surfaces, and the fitted
// skull then
//   * bounds the maxilla: the bone within `maxilla_margin_mm` of the fitted model maxilla, or
//     inside it, is maxilla; the rest of the skull above the mandible is cranium. On the model's
//     mean template that region spans the midface: up to the frontonasal suture (the maxilla's
//     top, 28 mm above orbitale), back to the PNS and the pterygoid plates, out to the zygomatic
//     arches just behind zygion (the model maxilla's extent: |x| <= 63, -53 <= y <= 26,
//     z >= -58 mm about the condyle midpoint, docs/ct-validation.md);
//   * places the 29 skeletal landmarks (the model's "skeletal" group at the fit, each moved to
//     the closest point of its part's segmented surface);
//   * re-splits the jaws (a voxel near the other fitted jaw and closer to it moves) and, in
//     segment_ct, turns pieces far from the fitted mandible or below it (hyoid, spine) into
//     other bone;
//   * bounds the face: the model face fitted to the skin, and the skin that projects onto it
//     inside its outer boundary.
//
//   SkullFit f = fit_skull(model, seg.mandible, seg.maxilla);
//   io::LandmarkSet lm = place_landmarks(model, f, {{"mandible", &seg.mandible}, ...});
#include <Eigen/Geometry>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/io/landmarks_io.hpp"
#include "sculptor/model/mesh_fit.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor::volume {

struct ModelGuideOptions {
  // Bone farther than this from the fitted model maxilla (and outside it) is cranium. A closest-
  // point fit slides along the bone: on a held-out LUCY subject the fitted maxilla is up to ~8 mm
  // off at the zygomatic arches, and 5 mm cut 4.2 ml of its maxilla, 8 mm 0.26 ml, 10 mm none
  // (tests/volume/model_guide_test.cpp); 10 = 8 + 2 mm.
  double maxilla_margin_mm = 10.0;
  double placement_distance_mm = 30.0;  // match radius of the first (placement) stage
  int placement_rounds = 15;
  int max_rounds = 30;  // of the second stage (shape, trait and placement)
  // ... which stops when the RMS changes by less (the CThead fit settles to 0.01 mm in 15 rounds)
  double tolerance_mm = 0.005;
  bool cut_face = true;
  // A fit is refused (SkullFit::fitted false, with the reason) when it turned the skull by more
  // than this from the orientation found in the anatomy (heads lie within ~20 degrees of it) or
  // fits the mandible worse than this RMS: held-out LUCY 0.6-1.0 mm, CThead 1.2 mm, headsq (3.2 mm
  // voxels, rami lost) 2.6 mm at 43 degrees.
  double max_rotation_deg = 30.0;
  double max_mandible_rms_mm = 2.0;
  // The jaw split after the fit: a voxel of one jaw within `resplit_within_mm` of the other
  // fitted jaw (or inside it) and closer to it than to its own fitted jaw by `resplit_closer_mm`
  // goes to the other: crowns flooded from the wrong jaw where enamel and bone look alike (an
  // 8-bit soft-tissue window), the contact slab of teeth in occlusion. On the held-out LUCY 8-bit
  // case (1 mm grid) the mandible's p95 is 1.03-1.17 mm for within 1.5-3 mm and closer by 0.25-0.5 mm
  // (tests/volume/model_guide_test.cpp); the middle of that plateau is the default.
  bool resplit = true;
  double resplit_within_mm = 1.5;
  double resplit_closer_mm = 0.5;
  void validate() const;
};

// The model's skull fitted to a CT's bone surfaces. `head` holds every model vertex of the
// fitted head in the CT's frame (the segmentation meshes' frame); `fitted` is false when there
// was nothing to fit (no mandible in the field of view) or the fit was refused (ModelGuideOptions:
// max_rotation_deg, max_mandible_rms_mm), with `reason`.
struct SkullFit {
  bool fitted = false;
  std::string reason;
  MeshFitResult fit;  // the second stage
  int placement_rounds = 0;
  bool placed_on_all_bone = false;  // the split's mandible was too small to place the model on
  double placement_seconds = 0, fit_seconds = 0;
  Eigen::MatrixX3d head;
  nlohmann::json to_json() const;  // per-part RMS, rounds, converged
};

// Two stages: placement of the mandible (the first 5 shape components, a wide match radius)
// from its centroid (when the split's mandible has under a third of the model mandible's area or
// cannot be placed: both model jaws on all the bone, from the skull's centroid), then every shape and trait component (the paper's lambda = 0.08 priors)
// with both model jaws matched to the union of the bone surfaces: a crown on the wrong side of
// the split still pulls the right jaw. One-sided (model -> scan): the bone may include the
// cranium and the spine. A fit that finds no bone within reach is a refusal (reason set).
SkullFit fit_skull(const SculptorModel& model, const TriMesh& mandible, const TriMesh& maxilla,
                   const ModelGuideOptions& options = {});

// The model's "skeletal" landmarks at the fit, each on the closest point of its part's surface
// (parts by name; a landmark whose part has no surface keeps the model's position).
io::LandmarkSet place_landmarks(const SculptorModel& model, const SkullFit& fit,
                                const std::vector<std::pair<std::string, const TriMesh*>>& surfaces);

// Signed distance to one fitted model part (CT frame; negative inside), clamped to +-cap_mm,
// on a grid of `step_mm` nodes (trilinear in between): a CT has millions of bone voxels, the
// part's box a few hundred thousand nodes. At a node the distance is exact and its sign that of
// the closest triangle's side; where no triangle is within the cap, -cap inside and +cap outside
// by a ray test (`deep_inside`; false: +cap, for callers that only look near the surface). In
// between it is off by at most about step / 2 where the surface bends.
class PartDistance {
 public:
  PartDistance(const SculptorModel& model, const SkullFit& fit, const std::string& part, double cap_mm,
               double step_mm = 2.0, bool deep_inside = true,
               const Eigen::AlignedBox3d& clip = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-1e300),
                                                                     Eigen::Vector3d::Constant(1e300)));
  double operator()(const Eigen::Vector3d& x) const;  // +cap outside the grid (the part's box + cap, clipped)

 private:
  Eigen::Vector3d lo_;
  Eigen::Vector3i n_;
  double step_, cap_;
  std::vector<float> value_;
};

// The model face fitted to the skin (from the skull's placement: rigid + 10 shape components),
// then the skin vertices whose closest point on it lies on a triangle away from its outer
// boundary (and within `max_distance_mm`), as one mesh (largest piece kept).
TriMesh crop_to_model_face(const TriMesh& skin, const SculptorModel& model, const SkullFit& fit,
                           double max_distance_mm = 25.0);

}  // namespace sculptor::volume
