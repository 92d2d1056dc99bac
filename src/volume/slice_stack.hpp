#pragma once
// DICOM slices (each with its own ImagePositionPatient) to a regular grid, resampling gantry
// tilt and uneven gaps away as dcm2niix and 3D Slicer do. Plain C++ (no ITK, no Eigen), so that
// it compiles fast and is unit-tested on synthetic stacks.
#include <array>
#include <string>
#include <vector>

#include "volume/itk_read.hpp"

namespace sculptor::volume::detail {

struct Slice {
  std::array<double, 3> position_mm{0, 0, 0};  // ImagePositionPatient (LPS): centre of pixel (0,0)
  std::vector<float> hu;                       // cols * rows values, i (along a row) fastest
  std::string file;                            // for messages
};

// One series' slices: a common orientation, size and pixel spacing, in any order.
struct SliceStack {
  int cols = 0, rows = 0;
  std::array<double, 3> row_dir{1, 0, 0}, col_dir{0, 1, 0};  // ImageOrientationPatient (LPS units)
  double spacing_i_mm = 1,
         spacing_j_mm = 1;     // along row_dir, along col_dir (PixelSpacing reversed)
  double single_slice_mm = 1;  // spacing along the normal when there is one slice
  std::vector<Slice> slices;
};

struct SliceStackOptions {
  // Relative spread (max - min) / mean of the gaps above which the stack is resampled: a DS
  // string's rounding is far below 1 %, a missing slice far above.
  double uneven_tolerance = 0.01;
  // Slice positions off the line along the normal by more than this fraction of a pixel are a tilt.
  double tilt_tolerance_px = 0.05;
  // Output slices in a gap wider than this many median gaps are counted and reported.
  double large_gap_factor = 3.0;
  float outside_hu = -1024.0f;  // air, for voxels outside every slice's footprint
  void validate() const;
};

// The stack as a grid with axes row_dir, col_dir, n = row_dir x col_dir (LPS). Collinear, evenly
// spaced slices are stacked as they are; otherwise they are resampled (see slice_stack.cpp).
// Throws FormatError for duplicate positions or inconsistent slices, naming the files.
RawVolume assemble_slice_stack(SliceStack stack, const SliceStackOptions& options,
                               SliceStackReport& report, std::vector<std::string>& warnings);

// Tilt of a line of slice positions against the normal of (row_dir, col_dir), in degrees.
double stack_tilt_deg(const std::vector<std::array<double, 3>>& positions_mm,
                      const std::array<double, 3>& row_dir, const std::array<double, 3>& col_dir);

}  // namespace sculptor::volume::detail
