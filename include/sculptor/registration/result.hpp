#pragma once
// What every template-to-scan registration takes besides the meshes, and what it reports.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/registration/landmarks.hpp"
#include "sculptor/registration/procrustes.hpp"

namespace sculptor::registration {

// Landmark correspondences: points on the template surface and where they are on the scan.
struct LandmarkPairs {
  std::vector<SurfaceLocation> on_template;
  Eigen::MatrixX3d on_target;  // one row per template landmark, scan frame, mm
  int size() const { return static_cast<int>(on_template.size()); }
  void validate(const TriMesh& template_mesh) const;  // rows match, faces in range, finite
};

// One stage (one node spacing, or one stiffness) of a non-rigid registration.
struct StageReport {
  std::string name;          // "sigma 20 mm", "lap 10", "alpha 100"
  int unknowns = 0;          // size of the sparse system
  int iterations = 0;        // correspondence updates
  double energy_start = 0;   // total energy at the first and last iteration
  double energy_end = 0;
  double data_energy = 0;         // E_d (last iteration)
  double landmark_energy = 0;     // E_lmk
  double regularisation_energy = 0;  // E_reg or E_lap
  double mean_distance_mm = 0;    // template -> scan, over the accepted matches
  int template_matches = 0;       // accepted template -> scan matches
  int scan_matches = 0;           // accepted scan -> template matches
  double seconds = 0;
  double correspondence_seconds = 0;  // closest-point searches
  double solve_seconds = 0;           // sparse factorisations and solves
  int folds_repaired = 0;  // flipped / near-flipped / collapsed triangles the fold guard found
  int folds_left = 0;      // ... and left (0 unless its rounds ran out)
};

struct RegistrationResult {
  TriMesh mesh;  // the template's triangles with registered vertices (scan frame)
  SimilarityTransform initial_alignment;  // landmark Procrustes (template -> scan)
  std::vector<StageReport> stages;
  double seconds = 0;
};

}  // namespace sculptor::registration
