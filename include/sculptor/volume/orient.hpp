#pragma once
// Orientation of a head CT from its anatomy (issue #14 §3): which voxel axis points to the
// subject's left, up and forward, decided from the head itself and compared with the header.
//
// The axis that runs along the body (superior/inferior) is the one the header puts nearest to
// up: CT slices are axial, coronal or sagittal, and a header may get signs wrong (a slice stack
// without orientation, slices stored top to bottom, a prone patient, anterior at the bottom of
// each image) far more often than the axes themselves. On the other two axes:
//  * left/right vs anterior/posterior: the head is mirror-symmetric about its mid-sagittal plane,
//    so the axis whose reflection maps the head (skin and bone masks) onto itself best is
//    left/right;
//  * anterior: the nose. Along the mid-sagittal band the skin profile of the face has a sharp
//    protrusion (the tip retreats on both sides within 12 mm), the back of the head does not;
//  * superior: the nose points down (below its tip the profile retreats faster, to the
//    subnasale, than above it along the dorsum), and the cranium, where in view, encloses the
//    brain above the facial skeleton and the neck, which leaves the field of view at the bottom;
//  * handedness: a symmetric head cannot show it, so the header's handedness (the sign of its
//    direction matrix) is kept; left follows from up and forward.
// A cue that is weak leaves the header's sign; the report lists each cue with its value.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sculptor/core/volume.hpp"

namespace sculptor::volume {

struct OrientOptions {
  double coarse_voxel_mm = 2.0;     // masks are analysed on a grid of about this spacing
  double nose_step_mm = 12.0;       // profile retreat measured this far above / below the tip
  double band_mm = 6.0;             // half-width of the mid-sagittal band of the profile
  double min_protrusion_mm = 2.0;   // front/back protrusions closer than this: no decision
  double min_superior_score = 0.5;  // |combined superior cue| below this: header kept
  void validate() const;
};

struct OrientationReport {
  // Voxel axis (0 = i, 1 = j, 2 = k) and sign pointing to the subject's left (+X), up (+Y) and
  // forward (+Z) according to the header and according to the anatomy.
  Eigen::Vector3i header_axis = {0, 2, 1}, anatomy_axis = {0, 2, 1};
  Eigen::Vector3i header_sign = {1, 1, -1}, anatomy_sign = {1, 1, -1};
  bool header_agrees = true;
  bool anterior_decided = false, superior_decided = false, left_right_decided = false;
  double symmetry_dice_lr = 0, symmetry_dice_ap = 0;  // mirror overlap of the masks
  double protrusion_front_mm = 0, protrusion_back_mm = 0;
  double bone_forward_mm = 0;    // bone centroid from the head's, along the anatomy's +A axis
  double nose_down_mm = 0;       // retreat below minus above the nose tip
  double cranium_cue = 0;        // (brain centroid - bone centroid) / head extent, toward up
  double neck_cue = 0;           // share of the head cut by the bottom vs the top of the grid
  double superior_score = 0;     // combined, > 0: the anatomy's up is the header's up
  Eigen::Matrix3d world_rotation = Eigen::Matrix3d::Identity();  // applied: p' = R p
  std::vector<std::string> evidence;
  std::string axes_string(bool anatomy) const;  // e.g. "i=L j=P k=S"
};

// Decides the orientation of a CT on the HU scale (skin and bone iso-levels in HU) and, when the
// anatomy disagrees with the header, rotates the volume's geometry (direction and origin; the
// voxels stay as stored) so that the model frame is anatomical. Returns what was decided.
OrientationReport orient_from_anatomy(VolumeI16& ct, double skin_iso_hu, double bone_iso_hu,
                                      const OrientOptions& options = {});

}  // namespace sculptor::volume
