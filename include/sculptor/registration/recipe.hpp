#pragma once
// The paper's registration recipe for one part, as one call (what `sculptor register` runs):
//
//   0. the scan checked: units (cm, inch, m: its size against the template's, which is in mm)
//      and defects (non-manifold edges, duplicate vertices,
//      small holes, flipped pieces, debris) repaired with a warning, or refused with `strict`
//      (core/mesh_repair.hpp);
//   1. without landmarks, a rigid placement: centroids, principal-axes candidates refined by
//      trimmed ICP, the best kept (placement.hpp); with landmarks, their Procrustes inside the
//      stages;
//   2. optionally the model's shape space fitted first (shape_prior.hpp; `--shape-prior`);
//   3. the non-rigid stages: embedded deformation for bone (node spacings 50, 20, 8, 2 mm, or
//      the refined 8-spacing schedule for the mandible), Laplacian registration for the face;
//      or a baseline (NICP, rigid ICP).
//
//   registration::PartRegistrationOptions o;
//   o.part = "mandible";
//   auto r = registration::register_part(template_mesh, scan, landmarks, o);
//   io::write_mesh("out.ply", r.result.mesh);
#include <Eigen/Core>
#include <optional>
#include <string>

#include "sculptor/core/geometry.hpp"
#include "sculptor/core/mesh.hpp"
#include "sculptor/core/mesh_repair.hpp"
#include "sculptor/registration/placement.hpp"
#include "sculptor/registration/result.hpp"
#include "sculptor/registration/shape_prior.hpp"

namespace sculptor::registration {

struct PartRegistrationOptions {
  std::string part = "mandible";   // mandible | maxilla | face
  std::string method = "paper";    // paper | nicp | rigid
  std::string stages = "refined";  // refined | paper (see EmbeddedDeformationOptions::refined_schedule)
  bool shape_prior = false;        // fit the given ShapePrior first (method paper only)
  bool match_rims = false;         // also match the template's boundary to the scan's
  bool repair_scan = true;         // repair the scan's defects and units (a warning says what was done)
  bool strict = false;             // refuse a scan with defects or in other units instead
  MeshRepairOptions repair{};
  bool allow_nonmanifold = false;  // accept a scan with edges shared by > 2 triangles (without repair)
  bool face_coarse_ed = false;     // face: embedded deformation 50, 20, 8 mm before the Laplacian
  PlacementOptions placement{};    // used when there are no landmarks
  int threads = 0;                 // 0 = all
  void validate() const;
};

struct PartRegistration {
  // The template's triangles with registered vertices in the scan's frame;
  // result.initial_alignment maps the template to the scan (placement included).
  RegistrationResult result;
  std::optional<ShapePriorFit> prior_fit;
  std::optional<Placement> placement;  // set when there were no landmarks
  MeshRepairReport scan_repair;        // what was repaired (nothing when repair_scan is off)
  double scan_unit_scale = 1.0;        // the scan (and its landmarks) were multiplied by this
  TriangleQuality quality;  // flips against the rigidly aligned template
  Eigen::VectorXd distance_mm;  // each registered vertex to the scan's surface
};

// prior: the template's shape space (needed for o.shape_prior). reg_weights: per-template-vertex
// E_reg weights for the bone stages (empty: uniform). The landmarks' on_target points are in the
// scan's units (scaled with it). Throws InvalidArgument for bad meshes
// (named by template_name / scan_name), options or landmarks.
PartRegistration register_part(const TriMesh& template_mesh, const TriMesh& scan,
                               const LandmarkPairs& landmarks, const PartRegistrationOptions& o,
                               const ShapePrior* prior = nullptr,
                               const Eigen::VectorXd& reg_weights = {},
                               const std::string& template_name = "the template",
                               const std::string& scan_name = "the scan");

}  // namespace sculptor::registration
