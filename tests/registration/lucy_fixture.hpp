#pragma once
// Virtual-LUCY registration fixtures: template = subject A, target = subject B re-meshed (its
// own triangulation and vertex count, plus noise), ground truth = subject B in the template's
// topology (vertex i of A corresponds to vertex i of B).
#include <cstdint>
#include <random>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/registration/result.hpp"
#include "sculptor/remesh/remesh.hpp"

namespace sculptor::test {

struct RegistrationCase {
  TriMesh template_mesh;
  TriMesh target;  // re-meshed
  TriMesh truth;   // subject B in the template's topology
  registration::LandmarkPairs landmarks;
  Eigen::VectorXi landmark_vertices;  // template vertex ids of the landmarks
};

inline const TriMesh& part_mesh(const anatomy::Subject& s, anatomy::Part part) {
  switch (part) {
    case anatomy::Part::Mandible: return s.mandible;
    case anatomy::Part::Maxilla: return s.maxilla;
    default: return s.face;
  }
}

inline RegistrationCase make_case(const anatomy::Subject& a, const anatomy::Subject& b,
                                  anatomy::Part part, int target_vertices, double noise_mm,
                                  double landmark_noise_mm = 0.0, std::uint64_t seed = 1,
                                  bool use_ibug = true) {
  RegistrationCase c;
  c.template_mesh = part_mesh(a, part);
  c.truth = part_mesh(b, part);
  c.target = remesh::remesh(c.truth, {.target_vertices = target_vertices, .noise_mm = noise_mm, .seed = seed});
  std::vector<int> ids;
  for (const auto* set : {&a.skeletal, &a.facial})
    for (const auto& l : *set)
      if (l.part == part) ids.push_back(l.vertex);
  if (part == anatomy::Part::Face && use_ibug)
    for (Eigen::Index i = 0; i < a.ibug68.size(); ++i) ids.push_back(a.ibug68(i));
  c.landmark_vertices.resize(static_cast<Eigen::Index>(ids.size()));
  c.landmarks.on_target.resize(static_cast<Eigen::Index>(ids.size()), 3);
  std::mt19937_64 rng(seed + 17);
  std::normal_distribution<double> gauss(0.0, landmark_noise_mm > 0 ? landmark_noise_mm : 1.0);
  for (size_t i = 0; i < ids.size(); ++i) {
    c.landmark_vertices(static_cast<Eigen::Index>(i)) = ids[i];
    c.landmarks.on_template.push_back(registration::vertex_location(c.template_mesh.F, ids[i]));
    Eigen::RowVector3d p = c.truth.V.row(ids[i]);
    if (landmark_noise_mm > 0) p += Eigen::RowVector3d(gauss(rng), gauss(rng), gauss(rng));
    c.landmarks.on_target.row(static_cast<Eigen::Index>(i)) = p;
  }
  return c;
}

}  // namespace sculptor::test
