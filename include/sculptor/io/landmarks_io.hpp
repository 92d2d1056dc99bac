#pragma once
// Landmark files: plain JSON and CSV, 3D Slicer markups (.mrk.json, .fcsv), iBUG .pts (2D).
//
// Frames: our model frame has +X to the subject's left, +Y up, +Z out of the face (DESIGN.md
// §2). Slicer files store LPS or RAS; we write LPS and convert on read:
//   L = x, P = -z, S = y   (RAS: R = -x, A = z, S = y).
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

namespace sculptor::io {

struct LandmarkSet {
  std::vector<std::string> names;  // one per row of points
  Eigen::MatrixX3d points;         // model frame, mm
};

struct Landmarks2D {
  Eigen::MatrixX2d points;  // pixels, x right, y down (iBUG convention, 0-based)
};

// By extension: ".mrk.json" (Slicer markups), ".json" (plain:
// {"landmarks":[{"name","x","y","z"}]}),
// ".fcsv" (Slicer), ".csv" (name,x,y,z with a header row). Slicer files are read in LPS or RAS
// (an .fcsv without a CoordinateSystem line, or with "= 0", is RAS) and written in LPS.
// Control points whose positionStatus is "undefined" have no position and are skipped.
LandmarkSet read_landmarks(const std::filesystem::path& path);
void write_landmarks(const std::filesystem::path& path, const LandmarkSet& landmarks);  // atomic

// iBUG .pts files ("version: 1", "n_points: N", "{ x y ... }") are 1-based, as in the 300-W
// annotations (and menpo's reader): read subtracts 1, write adds 1.
Landmarks2D read_pts(const std::filesystem::path& path);
void write_pts(const std::filesystem::path& path, const Landmarks2D& landmarks);  // atomic

}  // namespace sculptor::io
