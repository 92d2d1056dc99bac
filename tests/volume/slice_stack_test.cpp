// The slice stack resampler (src/volume/slice_stack.cpp) on synthetic stacks, without DICOM.
#include "volume/slice_stack.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "support/test_support.hpp"

namespace {

using namespace sculptor;
using namespace sculptor::volume::detail;

// A linear function of LPS position: reproduced exactly by bilinear + linear interpolation.
double ramp(const std::array<double, 3>& p) {
  return 50.0 + 2.0 * p[0] - 3.0 * p[1] + 7.0 * p[2];
}

// Slices of 8x6 pixels (0.5 x 0.6 mm) with oblique row/column vectors, slice s at offset[s]
// along the normal and offset[s] tan(tilt) along the column vector, given in reverse order.
SliceStack tilted_stack(const std::vector<double>& offset, double tilt_deg) {
  SliceStack st;
  st.cols = 8;
  st.rows = 6;
  const double c = std::cos(0.3), s = std::sin(0.3);
  st.row_dir = {c, s, 0};
  st.col_dir = {-s, c, 0};
  st.spacing_i_mm = 0.5;
  st.spacing_j_mm = 0.6;
  const std::array<double, 3> n{0, 0, 1}, origin{10, -20, 30};
  const double shear = std::tan(tilt_deg * M_PI / 180.0);
  for (std::size_t k = offset.size(); k-- > 0;) {
    Slice sl;
    sl.file = "slice" + std::to_string(k);
    for (int a = 0; a < 3; ++a)
      sl.position_mm[a] = origin[a] + offset[k] * (n[a] + shear * st.col_dir[a]);
    for (int j = 0; j < st.rows; ++j)
      for (int i = 0; i < st.cols; ++i) {
        std::array<double, 3> p;
        for (int a = 0; a < 3; ++a)
          p[a] = sl.position_mm[a] + i * st.spacing_i_mm * st.row_dir[a] +
                 j * st.spacing_j_mm * st.col_dir[a];
        sl.hu.push_back(static_cast<float>(ramp(p)));
      }
    st.slices.push_back(std::move(sl));
  }
  return st;
}

std::array<double, 3> world(const RawVolume& v, int i, int j, int k) {
  std::array<double, 3> p;
  for (int r = 0; r < 3; ++r)
    p[r] = v.origin[r] + v.direction[3 * r] * i * v.spacing[0] +
           v.direction[3 * r + 1] * j * v.spacing[1] + v.direction[3 * r + 2] * k * v.spacing[2];
  return p;
}

TEST(SliceStack, EvenUntiltedSlicesAreStackedAsTheyAre) {
  SliceStackReport report;
  std::vector<std::string> warnings;
  const RawVolume v =
      assemble_slice_stack(tilted_stack({0, 1.2, 2.4, 3.6}, 0), {}, report, warnings);
  EXPECT_FALSE(report.resampled);
  EXPECT_TRUE(warnings.empty());
  EXPECT_EQ(v.dims, (std::array<int, 3>{8, 6, 4}));
  EXPECT_NEAR(v.spacing[2], 1.2, 1e-9);
  for (int k = 0; k < 4; ++k)  // sorted back into position order
    EXPECT_FLOAT_EQ(v.voxels[static_cast<std::size_t>(k) * 48 + 9],
                    static_cast<float>(ramp(world(v, 1, 1, k))));
}

TEST(SliceStack, TiltedUnevenStackMatchesTheRampOnARegularGrid) {
  SliceStackReport report;
  std::vector<std::string> warnings;
  const std::vector<double> offsets{0, 0.7, 1.4, 3.0, 3.7, 7.0};
  const RawVolume v = assemble_slice_stack(tilted_stack(offsets, 20), {}, report, warnings);
  EXPECT_TRUE(report.resampled);
  EXPECT_NEAR(report.tilt_deg, 20, 1e-9);
  EXPECT_NEAR(report.min_gap_mm, 0.7, 1e-9);
  EXPECT_NEAR(report.max_gap_mm, 3.3, 1e-9);
  EXPECT_NEAR(report.spacing_mm, 0.7, 1e-9);  // the smallest gap, above the 0.5 mm pixels
  EXPECT_EQ(report.large_gap_slices, 4);      // 4.2 ... 6.3 mm inside the 3.3 mm gap (> 2.1)
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_EQ(v.dims[2], 11);
  // Every voxel whose projections onto both neighbouring slices fall inside them equals the
  // ramp at its world position; a voxel outside every slice is air.
  int checked = 0, air = 0;
  for (int k = 0; k < v.dims[2]; ++k)
    for (int j = 0; j < v.dims[1]; ++j)
      for (int i = 0; i < v.dims[0]; ++i) {
        const float x = v.voxels[(static_cast<std::size_t>(k) * v.dims[1] + j) * v.dims[0] + i];
        const std::array<double, 3> p = world(v, i, j, k);
        // Row of the point in the tilted slice through it (the shift grows with depth).
        const double depth = k * v.spacing[2];
        // Rows 2..3 keep both neighbours' rows inside 0..5 (the 3.3 mm gap shifts 2 rows).
        const double row = j - depth * std::tan(20 * M_PI / 180.0) / 0.6;
        if (row >= 2.0 && row <= 3.0) {
          EXPECT_NEAR(x, ramp(p), 1e-3) << i << " " << j << " " << k;
          ++checked;
        }
        air += x == -1024.0f;
      }
  EXPECT_GE(checked, 8 * 11);
  EXPECT_GT(air, 0);
}

TEST(SliceStack, DuplicatePositionsThrow) {
  SliceStackReport report;
  std::vector<std::string> warnings;
  const std::string m = test::error_message<FormatError>([&] {
    assemble_slice_stack(tilted_stack({0, 1, 1, 2}, 0), {}, report, warnings);
  });
  EXPECT_NE(m.find("duplicate slice position"), std::string::npos) << m;
  EXPECT_NE(m.find("slice1"), std::string::npos) << m;
}

}  // namespace
