#pragma once
// CT to meshes (`sculptor ct segment`): bone and skin segmentation, mandible / maxilla
// separation and surfaces, with a report of what was done (docs/ct-validation.md).
//
// segment_ct is a composition of the steps' functions, each callable on its own (the headers
// named below); steps (each timed in the report):
//  0. intensity calibration (calibrate.hpp: HU, HU + 1024, raw, 8-bit windows; levels from the
//     histogram) and orientation from anatomy (orient.hpp: up, forward from the head itself);
//  1. histogram (intensity_levels.hpp): air, soft-tissue and cortical-bone peaks; bone threshold
//     by Otsu on the part above soft tissue; iso-levels halfway between peaks (where a blurred
//     step edge lies);
//  2. head region (skin.hpp: head rests, tables cut off); bone mask (bone.hpp): hysteresis
//     (voxels >= the bone iso connected to voxels >= the Otsu threshold), marrow filled
//     (enclosed holes brighter than soft tissue), components below min size dropped unless they
//     touch a jaw (loose crowns);
//  3. jaws (jaw_separation.hpp): seeds (landmark file or automatic: chin = lowest anterior bone,
//     cranium/maxilla = highest bone, spine = lowest posterior midline bone if it reaches chin
//     level), then a seeded watershed on the bone's inside depth: labels flood from thick bone
//     toward thin bone, so fronts meet at the thin contacts (teeth in occlusion, condyle in its
//     fossa);
//  4. skin (skin.hpp): voxels above the skin iso, largest component, cavities filled (3D, then
//     per slice across the axial direction), cropped in front of the condyles;
//  5. surfaces: per label a field that equals the CT near that label's boundary and is pushed
//     outside/inside elsewhere, contoured at the iso by flying edges (bone.hpp, skin.hpp;
//     surface.hpp);
//  6. with a model (SegmentOptions::model): the model's skull fitted to the jaw surfaces
//     (model_guide.hpp); the jaws re-split by the fitted jaws, the bone above the mandible
//     outside the fitted maxilla becomes cranium, hyoid and spine are removed (model_cut.hpp),
//     the 29 skeletal landmarks are placed, and the face is cut where the model's face ends.
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/volume.hpp"
#include "sculptor/io/landmarks_io.hpp"
#include "sculptor/model/model.hpp"
#include "sculptor/volume/calibrate.hpp"
#include "sculptor/volume/model_guide.hpp"
#include "sculptor/volume/orient.hpp"

namespace sculptor::volume {

// Label volume values (0-3 are anatomy::TissueLabel's numbers, so ground truth compares directly).
// Removed: other bone (spine, hyoid, loose pieces); Cranium: the skull above the mandible outside
// the model's maxilla (only with a model).
enum class CtLabel : std::uint8_t { Air = 0, SoftTissue = 1, Maxilla = 2, Mandible = 3, Removed = 5, Cranium = 6 };

struct SegmentOptions {
  double bone_threshold_hu = 0.0;  // 0 = automatic (Otsu above soft tissue)
  double bone_iso_hu = 0.0;        // 0 = automatic (halfway between soft tissue and cortex peaks)
  double skin_iso_hu = 0.0;        // 0 = automatic (halfway between air and soft tissue peaks)
  double min_component_ml = 0.3;   // smaller bone pieces are dropped unless they touch a jaw
  double attach_mm = 2.0;          // ... "touch": within this distance
  bool separate_jaws = true;
  std::optional<io::LandmarkSet> landmarks;  // guides the jaw seeds (menton, ANS, ... by name)
  int smoothing_iterations = 15;
  double smoothing_passband = 0.1;
  int bone_target_vertices = 0;  // decimation targets (0 = keep the flying-edges density)
  int face_target_vertices = 0;
  // The skin is contoured on blocks of about this size (0 = the CT's own voxels): tens of
  // thousands of face vertices rather than millions at 0.48 mm.
  double face_resolution_mm = 1.0;
  bool crop_face = true;  // keep the skin in front of the condyles only
  bool remove_objects = true;  // cut head rests, tables, masks off the head (masks.hpp head_region)
  int threads = 0;        // 0 = all (OpenMP)
  int num_threads() const;  // threads, or all when 0
  // What the stored values mean is inferred from the histogram unless `calibrate` is off (the
  // values are then HU as given); `calibration.stored_is_hu` keeps the values but still detects
  // clipping and saturation (a window given by the user).
  bool calibrate = true;
  CalibrateOptions calibration;
  // Orientation decided from the anatomy (the header's is kept where a cue is weak); off: the
  // header's orientation as read.
  bool orient_from_anatomy = true;
  OrientOptions orientation;
  // The model whose skull guides the cut of maxilla and cranium, the landmarks and the face's
  // extent (step 6); null: no cranium label, no landmarks, the face cropped in front of the
  // condyles. Not owned; must outlive the call.
  const SculptorModel* model = nullptr;
  ModelGuideOptions guide;
  std::function<void(const std::string& step)> progress;  // called at the start of each step
};

struct SegmentReport {
  double air_peak_hu = 0, soft_peak_hu = 0, cortical_peak_hu = 0;
  double bone_threshold_hu = 0, bone_iso_hu = 0, skin_iso_hu = 0;
  double mandible_ml = 0, maxilla_ml = 0, cranium_ml = 0, head_ml = 0, removed_ml = 0, objects_removed_ml = 0;
  int mandible_vertices = 0, maxilla_vertices = 0, cranium_vertices = 0, face_vertices = 0;
  std::string seeds;  // how the jaw seeds were found
  std::vector<std::pair<std::string, double>> timings_s;
  std::vector<std::string> warnings;
  nlohmann::json intensity, orientation;  // what calibration and orientation inferred, and why
  nlohmann::json model_fit;               // SkullFit::to_json (with a model)
  nlohmann::json to_json() const;
};

struct Segmentation {
  TriMesh mandible, maxilla, face;  // model frame, mm; bones closed; face open (cropped)
  TriMesh cranium;                  // with a model: the skull above the mandible outside the maxilla
  io::LandmarkSet landmarks;        // with a model: the 29 skeletal landmarks on the bones
  SkullFit skull;                   // with a model: the fit that placed them
  VolumeU8 labels;                  // CtLabel per voxel, on the input grid
  SegmentReport report;
};

// Throws InvalidArgument for an empty volume or bad options, and NumericalError when there is
// no tissue (all air) or no bone; a missing jaw (cropped volume) is a warning, not an error.
Segmentation segment_ct(const VolumeI16& ct, const SegmentOptions& options = {});

}  // namespace sculptor::volume
