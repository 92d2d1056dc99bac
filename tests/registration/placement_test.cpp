// Rigid placement without landmarks (placement.hpp) on virtual-LUCY parts moved into other frames:
// a consistency check (template and scan come from the same procedural anatomy, two subjects).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/registration/placement.hpp"

namespace {

namespace sa = sculptor::anatomy;
namespace sr = sculptor::registration;
using sculptor::TriMesh;

sa::AnatomyOptions coarse() { return {sa::AnatomyResolution::coarse(), 0, {}}; }
const TriMesh& part_of(const sa::Subject& s, sa::Part p) {
  return p == sa::Part::Mandible ? s.mandible : p == sa::Part::Maxilla ? s.maxilla : s.face;
}

// The scan of subject 2 turned by R about its centroid and moved by t; returns the template's
// mean distance to the scan's true pose after placement (vertex-wise against the template moved
// by the known transform would need correspondence, so: template placed -> true-pose scan surface).
struct Placed {
  double mean_mm;
  std::string chosen;
  double in_frame_mm;  // the same template placed on the unmoved scan
};
Placed place(sa::Part part, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  const sa::Subject a = sa::generate_subject(sa::sample_params(1), coarse());
  const sa::Subject b = sa::generate_subject(sa::sample_params(2), coarse());
  const TriMesh& templ = part_of(a, part);
  TriMesh scan = part_of(b, part);
  const TriMesh truth = scan;
  const Eigen::RowVector3d c = scan.V.colwise().mean();
  scan.V = ((scan.V.rowwise() - c) * R.transpose()).rowwise() + (c + t.transpose());
  const sr::Placement p = sr::place_rigidly(templ, scan);
  // Back into the true frame: x_true = R^T (x - c - t) + c.
  const Eigen::MatrixX3d placed = p.transform.apply(templ.V);
  const Eigen::MatrixX3d back = ((placed.rowwise() - (c + t.transpose())) * R).rowwise() + c;
  const double mean = sculptor::surface_distances(back, truth).mean();
  const Eigen::MatrixX3d same = sr::place_rigidly(templ, truth).transform.apply(templ.V);
  const double in_frame = sculptor::surface_distances(same, truth).mean();
  std::printf("%s: placed by %s, score %.2f mm; mean distance in the true frame %.3f mm (in-frame placement %.3f)\n",
              sa::to_string(part), p.chosen.c_str(), p.score_mm, mean, in_frame);
  return {mean, p.chosen, in_frame};
}

Eigen::Matrix3d turn(double deg, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(deg * std::numbers::pi / 180.0, axis.normalized()).toRotationMatrix();
}

TEST(Placement, InFrameScanKeepsAnEarlyCandidate) {
  const Placed p = place(sa::Part::Mandible, Eigen::Matrix3d::Identity(), {3, -4, 5});
  EXPECT_TRUE(p.chosen == "as given" || p.chosen == "centroids") << p.chosen;
  EXPECT_LE(p.mean_mm, p.in_frame_mm + 0.05);  // measured: equal (0.725 mm)
}

TEST(Placement, ScanFarFromTheOriginIsPlaced) {
  // A scan 1.6 m from the template (a full-body export). Here ICP from "as given" still finds
  // matches; on the MakeHuman head (bench/real_face_fit) it found none and threw, which ended the
  // whole placement: a failing start now drops out and the others run (placement.cpp).
  const Placed p = place(sa::Part::Mandible, Eigen::Matrix3d::Identity(), {0, 1600, 40});
  EXPECT_LE(p.mean_mm, p.in_frame_mm + 0.05);
}

TEST(Placement, ScansTurnedFarFromTheTemplateFrameArePlaced) {
  // A z-up export (90 degrees about x), a scan lying on its side and one turned face-back:
  // beyond what centroids + ICP reach. Two different subjects, so the placement of the template
  // on the unmoved scan sets the floor (measured 0.725, 0.417, 1.888 mm: mandible, maxilla, face,
  // the face's extents differ); every turned scan was placed within 0.001 mm of it. Bound: the
  // floor + 0.05 mm.
  for (const auto& [R, what] : {std::pair{turn(90, {1, 0, 0}), "90 deg about x"},
                                std::pair{turn(180, {0, 1, 0}), "180 deg about y"},
                                std::pair{turn(120, {1, 1, 0.3}), "120 deg about (1, 1, 0.3)"}}) {
    SCOPED_TRACE(what);
    for (sa::Part part : {sa::Part::Mandible, sa::Part::Maxilla, sa::Part::Face}) {
      const Placed p = place(part, R, {40, 10, -25});
      EXPECT_LE(p.mean_mm, p.in_frame_mm + 0.05) << sa::to_string(part);
    }
  }
}

}  // namespace
