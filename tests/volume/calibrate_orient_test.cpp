// Intensity calibration and orientation from anatomy on hard variants of a synthetic LUCY CT
// (issue #14 robustness suite, fast part): the encodings a real export uses, and the head
// stored upside down, prone, with anterior at the bottom of each image; each inferred decision
// is checked against the truth the variant was made with, and the segmented jaws against the
// ground-truth meshes. Synthetic data: this shows consistency with our own CT synthesis, not
// realism (the real heads are in real_ct_test.cpp).
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/ct_synthesis.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/volume/calibrate.hpp"
#include "sculptor/volume/orient.hpp"
#include "sculptor/volume/segment.hpp"
#include "volume/coarse_lucy.hpp"

namespace {

using namespace sculptor;

using Lucy = test::CoarseLucy;

// Seed 21 (the robustness suite's subject).
const Lucy& lucy() {
  static const Lucy l = test::make_coarse_lucy(21);
  return l;
}

// The volume's values through an affine map, or an 8-bit window [lo, hi] -> 0..255.
VolumeI16 mapped(const VolumeI16& v, double slope, double offset) {
  VolumeI16 r = v;
  for (std::int16_t& x : r.voxels) x = static_cast<std::int16_t>(std::lround(slope * x + offset));
  return r;
}
VolumeI16 windowed(const VolumeI16& v, double lo, double hi) {
  VolumeI16 r = v;
  for (std::int16_t& x : r.voxels)
    x = static_cast<std::int16_t>(std::lround(std::clamp((x - lo) / (hi - lo) * 255.0, 0.0, 255.0)));
  return r;
}

// The voxels reversed along some axes while the header stays (what a file without orientation,
// or with a wrong one, gives): the head is stored turned or mirrored.
VolumeI16 stored_reversed(const VolumeI16& v, bool ri, bool rj, bool rk) {
  VolumeI16 r = v;
  for (int k = 0; k < v.dims.z(); ++k)
    for (int j = 0; j < v.dims.y(); ++j)
      for (int i = 0; i < v.dims.x(); ++i)
        r.at(ri ? v.dims.x() - 1 - i : i, rj ? v.dims.y() - 1 - j : j, rk ? v.dims.z() - 1 - k : k) = v.at(i, j, k);
  return r;
}

TEST(Calibration, RecognisesTheEncodingsOfRealExports) {
  const VolumeI16& hu = lucy().hu;
  struct Case {
    const char* name;
    VolumeI16 v;
    volume::IntensityEncoding encoding;
    bool saturated, clipped;
  };
  const std::vector<Case> cases = {
      {"hu", hu, volume::IntensityEncoding::Hounsfield, false, false},
      {"hu+1024", mapped(hu, 1, 1024), volume::IntensityEncoding::HounsfieldPlus1024, false, false},
      {"raw offset +400", mapped(hu, 1, 400), volume::IntensityEncoding::RawScaled, false, false},
      {"cbct grey 0.5x+1500", mapped(hu, 0.5, 1500), volume::IntensityEncoding::RawScaled, false, false},
      {"8-bit soft-tissue window -160..240", windowed(hu, -160, 240), volume::IntensityEncoding::Window8BitSoftTissue, true, true},
      {"8-bit bone window -700..2300", windowed(hu, -700, 2300), volume::IntensityEncoding::Window8BitBone, false, true},
      {"8-bit full range -1000..2000", windowed(hu, -1000, 2000), volume::IntensityEncoding::Window8BitFull, false, false},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const volume::IntensityCalibration cal = volume::calibrate_intensity(c.v);
    EXPECT_EQ(volume::to_string(cal.encoding), std::string(volume::to_string(c.encoding)));
    EXPECT_EQ(cal.bone_saturated, c.saturated);
    EXPECT_EQ(cal.air_clipped, c.clipped);
    EXPECT_FALSE(cal.reasons.empty());
    // Soft tissue lands on 40 HU within 25 HU (the synthesis' value; the mode of a noisy
    // partial-volume histogram, so a few HU either way), and where air is resolved, air on
    // -1000 within 40 HU.
    EXPECT_NEAR(cal.to_hu(cal.soft_stored), 40.0, 25.0);
    if (!c.clipped) {
      EXPECT_NEAR(cal.to_hu(cal.air_stored), -1000.0, 40.0);
    }
  }
  // The integer encodings are recovered exactly (a snapped slope and intercept) or, for the raw
  // offsets, within 40 HU.
  EXPECT_DOUBLE_EQ(volume::calibrate_intensity(mapped(hu, 1, 1024)).intercept, -1024.0);
  EXPECT_NEAR(volume::calibrate_intensity(mapped(hu, 1, 400)).intercept, -400.0, 40.0);
  EXPECT_NEAR(volume::calibrate_intensity(mapped(hu, 0.5, 1500)).slope, 2.0, 0.1);
}

TEST(Orientation, HeaderThatAgreesIsKept) {
  VolumeI16 v = lucy().hu;
  const volume::OrientationReport r = volume::orient_from_anatomy(v, -480, 770);
  for (const std::string& e : r.evidence) std::printf("  %s\n", e.c_str());
  EXPECT_TRUE(r.header_agrees) << r.axes_string(true);
  EXPECT_TRUE(r.anterior_decided);
  EXPECT_TRUE(r.left_right_decided);
  EXPECT_GT(r.symmetry_dice_lr, r.symmetry_dice_ap);
  EXPECT_TRUE(v.direction.isApprox(lucy().hu.direction));
}

TEST(Orientation, TurnedAndReversedStorageIsFoundFromTheAnatomy) {
  // (i, j, k) reversed: prone (i and j: a 180 degree turn about the body axis); upside down
  // (j and k: slices stored top to bottom, with anterior at the bottom of each image turned with
  // them); anterior at the bottom of each image only (j: a mirror, so handedness cannot be
  // recovered: up and forward must still be right).
  for (const auto& [ri, rj, rk] : {std::tuple{true, true, false}, std::tuple{false, true, true},
                                   std::tuple{false, true, false}, std::tuple{false, false, true}}) {
    SCOPED_TRACE(testing::Message() << "reversed i " << ri << " j " << rj << " k " << rk);
    VolumeI16 v = stored_reversed(lucy().hu, ri, rj, rk);
    const volume::OrientationReport r = volume::orient_from_anatomy(v, -480, 770);
    for (const std::string& e : r.evidence) std::printf("  %s\n", e.c_str());
    EXPECT_FALSE(r.header_agrees);
    // The true frame: voxel axis j points posterior (-Z) when not reversed, k up, i left.
    EXPECT_EQ(r.anatomy_axis, Eigen::Vector3i(0, 2, 1));
    EXPECT_EQ(r.anatomy_sign(1), rk ? -1 : 1) << r.axes_string(true);
    EXPECT_EQ(r.anatomy_sign(2), rj ? 1 : -1) << r.axes_string(true);
    // A proper turn (an even number of reversals) is recovered exactly, left included.
    if ((ri + rj + rk) % 2 == 0) {
      EXPECT_EQ(r.anatomy_sign(0), ri ? -1 : 1);
    }
  }
}

TEST(Orientation, SegmentedJawsOfTurnedAndWindowedVariantsMatchTheTruth) {
  // Against the ground truth. At this test's 1 x 1 x 1.5 mm the HU volume itself gives
  // 0.562 / 1.62 mm (mandible) and 0.560 / 1.59 mm (maxilla), over the goal of 0.5 / 1.5
  // mm, which is met at LUCY's 0.48 mm (docs/ct-validation.md). Turned storage and the integer
  // encodings must give what the HU volume gives (0.02 mm: the same voxels, other rounding).
  // The 8-bit soft-tissue window saturates bone and enamel alike, so the occlusal plane and the
  // crown seeds are lost; measured 0.763 / 6.31 mm mandible, 0.458 / 0.85 maxilla: bounded here
  // at the measurement + 10 %, the goal missed (docs/ct-validation.md says so).
  const VolumeI16& hu = lucy().hu;
  auto distances = [&](const VolumeI16& v, const char* name) {
    const volume::Segmentation s = volume::segment_ct(v);
    const DistanceStats mand = symmetric_surface_distance(s.mandible, lucy().subject.mandible);
    const DistanceStats maxi = symmetric_surface_distance(s.maxilla, lucy().subject.maxilla);
    std::printf("%-28s mandible %.3f / %.2f mm, maxilla %.3f / %.2f mm, %s\n", name, mand.mean_mm, mand.p95_mm, maxi.mean_mm,
                maxi.p95_mm, s.report.orientation.value("anatomy", std::string("-")).c_str());
    return std::array<double, 4>{mand.mean_mm, mand.p95_mm, maxi.mean_mm, maxi.p95_mm};
  };
  const std::array<double, 4> base = distances(hu, "hu");
  EXPECT_LE(base[0], 0.62);
  EXPECT_LE(base[2], 0.62);
  const std::vector<std::pair<const char*, VolumeI16>> same = {
      {"prone", stored_reversed(hu, true, true, false)},
      {"upside down", stored_reversed(hu, false, true, true)},
      {"hu+1024", mapped(hu, 1, 1024)},
  };
  for (const auto& [name, v] : same) {
    SCOPED_TRACE(name);
    const std::array<double, 4> d = distances(v, name);
    for (int q = 0; q < 4; ++q) EXPECT_NEAR(d[q], base[q], 0.02) << q;
  }
  const std::array<double, 4> w = distances(windowed(hu, -160, 240), "8-bit soft-tissue window");
  EXPECT_LE(w[0], 0.84);
  EXPECT_LE(w[1], 6.95);
  EXPECT_LE(w[2], 0.51);
  EXPECT_LE(w[3], 0.94);
}

}  // namespace
