// DICOM series: written with volume::write_dicom_series (GDCM), read back with read_volume
// (ITK + GDCM). File names are shuffled so that name order differs from position order.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <random>

#include "sculptor/core/file.hpp"
#include "sculptor/volume/dicom.hpp"
#include "sculptor/volume/read_volume.hpp"
#include "support/test_support.hpp"

namespace {

using namespace sculptor;
using sculptor::test::error_message;
using sculptor::test::TempDir;
namespace fs = std::filesystem;

VolumeI16 phantom(Eigen::Vector3i dims, const Eigen::Matrix3d& direction) {
  VolumeI16 v;
  v.dims = dims;
  v.spacing_mm = {0.48, 0.6, 1.25};
  v.origin_mm = {-12.5, 30.25, 41.0};
  v.direction = direction;
  v.voxels.resize(v.num_voxels());
  for (int k = 0; k < dims.z(); ++k)  // every slice different: a swapped slice shows
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i)
        v.at(i, j, k) = static_cast<std::int16_t>(-1000 + 97 * k + 13 * j + 3 * i + (i * j * k) % 7);
  return v;
}

// Renames the files of dir to random names (reversing their name order half of the time).
void shuffle_names(const fs::path& dir, std::uint64_t seed) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<int> order(files.size());
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(seed);
  std::shuffle(order.begin(), order.end(), rng);
  for (std::size_t f = 0; f < files.size(); ++f)
    fs::rename(files[f], dir / fmt::format("x{:03d}", order[f]));  // no extension, as on scanners
}

void expect_same(const VolumeI16& a, const VolumeI16& b) {
  EXPECT_EQ(a.dims, b.dims);
  EXPECT_LT((a.spacing_mm - b.spacing_mm).norm(), 1e-4) << b.spacing_mm.transpose();
  EXPECT_LT((a.origin_mm - b.origin_mm).norm(), 1e-3) << b.origin_mm.transpose();
  EXPECT_LT((a.direction - b.direction).norm(), 1e-5) << b.direction;
  EXPECT_TRUE(a.voxels == b.voxels);
}

TEST(Dicom, SeriesRoundTripsWithShuffledFileNames) {
  TempDir dir;
  const VolumeI16 v = phantom({9, 7, 6}, axial_direction());
  EXPECT_EQ(volume::write_dicom_series(dir / "s", v), 6);
  shuffle_names(dir / "s", 1);
  volume::VolumeInfo info;
  const VolumeI16 r = volume::read_volume(dir / "s", {}, &info);
  EXPECT_EQ(info.format, "dicom");
  EXPECT_EQ(info.files, 6);
  EXPECT_DOUBLE_EQ(info.rescale_intercept, -1024.0);  // stored as HU + 1024
  EXPECT_DOUBLE_EQ(info.rescale_slope, 1.0);
  expect_same(v, r);
}

TEST(Dicom, SlopeInterceptAndObliqueOrientation) {
  TempDir dir;
  // An oblique, prone-like frame: rotated 20 degrees about the model's y axis, then 180 degrees
  // about z (the rows run toward the patient's right, the columns toward anterior).
  const Eigen::Matrix3d rot =
      (Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  VolumeI16 v = phantom({8, 6, 5}, rot * axial_direction());
  for (std::int16_t& x : v.voxels) x = static_cast<std::int16_t>(2 * (x / 2));  // even: exact at slope 2
  volume::DicomSeriesOptions o;
  o.rescale_slope = 2.0;
  o.rescale_intercept = -2048.0;
  volume::write_dicom_series(dir / "s", v, o);
  shuffle_names(dir / "s", 2);
  volume::VolumeInfo info;
  const VolumeI16 r = volume::read_volume(dir / "s", {}, &info);
  EXPECT_DOUBLE_EQ(info.rescale_slope, 2.0);
  EXPECT_DOUBLE_EQ(info.rescale_intercept, -2048.0);
  expect_same(v, r);
}

TEST(Dicom, LeftHandedVolumeIsWrittenAsTheSameGrid) {
  TempDir dir;
  Eigen::Matrix3d d = axial_direction();
  d.col(2) = -d.col(2);  // slices stored top to bottom
  const VolumeI16 v = phantom({5, 4, 7}, d);
  volume::write_dicom_series(dir / "s", v);
  const VolumeI16 r = volume::read_volume(dir / "s");
  ASSERT_EQ(r.dims, v.dims);
  // Same points with the same values: k reversed.
  for (int k = 0; k < v.dims.z(); ++k) {
    const int kr = v.dims.z() - 1 - k;
    EXPECT_LT((r.world(2, 3, kr) - v.world(2, 3, k)).norm(), 1e-3) << k;
    EXPECT_EQ(r.at(2, 3, kr), v.at(2, 3, k)) << k;
  }
}

// A linear ramp in world (model frame) coordinates: bilinear and linear interpolation
// reproduce it exactly, so a resampled voxel must equal the ramp at its own world position.
double ramp_hu(const Eigen::Vector3d& p) { return 100.0 + 3.0 * p.x() + 5.0 * p.y() - 4.0 * p.z(); }

// A volume whose slice k was scanned at offset[k] along d_k, shifted by offset[k] tan(tilt)
// along d_j (what write_dicom_series writes with those options), holding the ramp there.
VolumeI16 ramp_slices(Eigen::Vector3i dims, const std::vector<double>& offset, double tilt_deg) {
  VolumeI16 v;
  v.dims = dims;
  v.spacing_mm = {0.8, 0.7, 1.5};
  v.origin_mm = {-7.0, 4.0, -3.0};
  v.direction = axial_direction();
  v.voxels.resize(v.num_voxels());
  const double shear = std::tan(tilt_deg * M_PI / 180.0);
  for (int k = 0; k < dims.z(); ++k)
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i) {
        const double t = offset.empty() ? k * v.spacing_mm.z() : offset[k];
        const Eigen::Vector3d p = v.world(i, j, 0) + t * v.direction.col(2) + t * shear * v.direction.col(1);
        v.at(i, j, k) = static_cast<std::int16_t>(std::lround(ramp_hu(p)));
      }
  return v;
}

TEST(Dicom, DuplicateAndTruncatedSlicesGiveClearErrors) {
  TempDir dir;
  const VolumeI16 v = phantom({6, 5, 4}, axial_direction());
  // One series, every position twice (the same series UID written twice).
  volume::DicomSeriesOptions o;
  o.series_uid = "1.2.826.0.1.3680043.2.1125.1.42";
  o.study_uid = "1.2.826.0.1.3680043.2.1125.1.43";
  o.file_prefix = "A";
  volume::write_dicom_series(dir / "dup", v, o);
  o.file_prefix = "B";
  volume::write_dicom_series(dir / "dup", v, o);
  std::string m = error_message<FormatError>([&] { volume::read_volume(dir / "dup"); });
  EXPECT_NE(m.find("duplicate slice position"), std::string::npos) << m;
  // A truncated slice file.
  volume::write_dicom_series(dir / "cut", v);
  const std::string bytes = read_file_bytes(dir / "cut" / "CT0002.dcm");
  write_bytes_atomic(dir / "cut" / "CT0002.dcm", bytes.substr(0, bytes.size() / 2));
  m = error_message<FormatError>([&] { volume::read_volume(dir / "cut"); });
  EXPECT_NE(m.find("cut"), std::string::npos) << m;
  // Cut anywhere (GDCM itself aborts on many of these): always a FormatError naming the file.
  for (std::size_t cut = 0; cut < bytes.size(); cut += 29) {
    write_bytes_atomic(dir / "cut" / "CT0002.dcm", bytes.substr(0, cut));
    m = error_message<FormatError>([&] { volume::read_volume(dir / "cut"); });
    EXPECT_NE(m.find("CT0002.dcm"), std::string::npos) << cut << ": " << m;
  }
  // Stray non-DICOM files (notes, a licence, in a sub-folder too) are skipped with a warning.
  write_bytes_atomic(dir / "cut" / "CT0002.dcm", bytes);
  write_bytes_atomic(dir / "cut" / "notes.txt", "scanned on Monday\n");
  fs::create_directories(dir / "cut" / "extra");
  write_bytes_atomic(dir / "cut" / "extra" / "LICENSE", "BSD 2-Clause License\n");
  volume::VolumeInfo info;
  const VolumeI16 r = volume::read_volume(dir / "cut", {}, &info);
  expect_same(v, r);
  ASSERT_EQ(info.warnings.size(), 1u);
  EXPECT_NE(info.warnings[0].find("skipped 2 non-DICOM files"), std::string::npos) << info.warnings[0];
  EXPECT_NE(info.warnings[0].find("notes.txt"), std::string::npos) << info.warnings[0];
  // Bad input to the writer.
  EXPECT_NE(error_message<InvalidArgument>([&] { volume::write_dicom_series(dir / "e", VolumeI16{}); }).find("empty"),
            std::string::npos);
  VolumeI16 big = v;
  big.voxels[3] = 32000;  // 32000 + 1024 does not fit int16
  EXPECT_NE(error_message<NumericalError>([&] { volume::write_dicom_series(dir / "big", big); }).find("int16"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "big"));
}

TEST(Dicom, MissingSliceIsInterpolatedOntoARegularGrid) {
  TempDir dir;
  const VolumeI16 v = phantom({6, 5, 6}, axial_direction());
  volume::write_dicom_series(dir / "gap", v);
  fs::remove(dir / "gap" / "CT0003.dcm");
  volume::VolumeInfo info;
  const VolumeI16 r = volume::read_volume(dir / "gap", {}, &info);
  EXPECT_TRUE(info.resampled);
  EXPECT_NEAR(info.min_gap_mm, 1.25, 1e-4);
  EXPECT_NEAR(info.max_gap_mm, 2.5, 1e-4);
  EXPECT_NEAR(info.slice_spacing_mm, 1.25, 1e-4);
  EXPECT_NEAR(info.tilt_deg, 0.0, 1e-3);
  EXPECT_EQ(info.large_gap_slices, 0);  // 2.5 mm is 2 spacings, not more than 3
  ASSERT_FALSE(info.warnings.empty());
  EXPECT_NE(info.warnings[0].find("uneven slice gaps"), std::string::npos) << info.warnings[0];
  ASSERT_EQ(r.dims, v.dims);
  EXPECT_LT((r.spacing_mm - v.spacing_mm).norm(), 1e-4);
  EXPECT_LT((r.origin_mm - v.origin_mm).norm(), 1e-3);
  EXPECT_LT((r.direction - v.direction).norm(), 1e-5);
  // Slices read are exact; the missing one is the mean of its neighbours, to the rounding to
  // int16 (0.5 HU).
  for (int k = 0; k < v.dims.z(); ++k)
    for (int j = 0; j < v.dims.y(); ++j)
      for (int i = 0; i < v.dims.x(); ++i) {
        const double want = k == 3 ? 0.5 * (v.at(i, j, 2) + v.at(i, j, 4)) : v.at(i, j, k);
        ASSERT_LE(std::abs(r.at(i, j, k) - want), 0.5) << i << " " << j << " " << k;
      }
}

TEST(Dicom, UnevenGapsAreResampledAndLargeGapsCounted) {
  TempDir dir;
  const std::vector<double> offsets{0.0, 1.0, 2.5, 3.5, 8.0, 9.0};  // gaps 1, 1.5, 1, 4.5, 1 mm
  const VolumeI16 v = ramp_slices({12, 10, 6}, offsets, 0.0);
  volume::DicomSeriesOptions o;
  o.slice_offsets_mm = offsets;
  volume::write_dicom_series(dir / "s", v, o);
  shuffle_names(dir / "s", 3);
  volume::VolumeInfo info;
  const VolumeI16 r = volume::read_volume(dir / "s", {}, &info);
  EXPECT_TRUE(info.resampled);
  EXPECT_NEAR(info.min_gap_mm, 1.0, 1e-4);
  EXPECT_NEAR(info.max_gap_mm, 4.5, 1e-4);
  EXPECT_NEAR(info.slice_spacing_mm, 1.0, 1e-4);  // the smallest gap (above 0.8 / 0.7 in-plane)
  EXPECT_EQ(info.large_gap_slices, 4);             // 4, 5, 6, 7 mm lie inside the 4.5 mm gap
  EXPECT_EQ(r.dims, Eigen::Vector3i(12, 10, 10));
  EXPECT_LT((r.spacing_mm - Eigen::Vector3d(0.8, 0.7, 1.0)).norm(), 1e-4);
  EXPECT_LT((r.origin_mm - v.origin_mm).norm(), 1e-3);
  EXPECT_LT((r.direction - v.direction).norm(), 1e-5);
  // Every voxel equals the ramp at its world position: 0.5 HU from the writer's rounding, 0.5
  // from the reader's.
  double worst = 0;
  for (int k = 0; k < r.dims.z(); ++k)
    for (int j = 0; j < r.dims.y(); ++j)
      for (int i = 0; i < r.dims.x(); ++i) worst = std::max(worst, std::abs(r.at(i, j, k) - ramp_hu(r.world(i, j, k))));
  EXPECT_LE(worst, 1.0);
}

TEST(Dicom, GantryTiltIsResampledAway) {
  TempDir dir;
  const double tilt = 15.0;
  const VolumeI16 v = ramp_slices({20, 16, 10}, {}, tilt);
  volume::DicomSeriesOptions o;
  o.gantry_tilt_deg = tilt;
  volume::write_dicom_series(dir / "s", v, o);
  volume::VolumeInfo info;
  const VolumeI16 r = volume::read_volume(dir / "s", {}, &info);
  EXPECT_TRUE(info.resampled);
  EXPECT_NEAR(info.tilt_deg, tilt, 1e-3);
  ASSERT_EQ(info.series.size(), 1u);
  EXPECT_NEAR(info.series[0].tilt_deg, tilt, 1e-3);
  EXPECT_NEAR(info.slice_spacing_mm, 1.5, 1e-4);
  EXPECT_LT((r.direction - v.direction).norm(), 1e-5);  // axes row, column, slice normal
  EXPECT_LT((r.spacing_mm - v.spacing_mm).norm(), 1e-4);
  // The footprint union: 9 slices of 1.5 mm shift the last one 13.5 tan 15 = 3.6 mm = 5.2 rows.
  EXPECT_EQ(r.dims, Eigen::Vector3i(20, 16 + 6, 10));
  // Inside the sheared slices (a row's margin): the ramp at the voxel's world position;
  // well outside: air.
  const double shear = std::tan(tilt * M_PI / 180.0);
  int inside = 0, outside = 0;
  double worst = 0;
  for (int k = 0; k < r.dims.z(); ++k)
    for (int j = 0; j < r.dims.y(); ++j)
      for (int i = 0; i < r.dims.x(); ++i) {
        const Eigen::Vector3d p = r.world(i, j, k), rel = v.direction.transpose() * (p - v.origin_mm);
        const double jj = (rel.y() - rel.z() * shear) / v.spacing_mm.y();  // row in the tilted slice
        if (jj >= 1 && jj <= v.dims.y() - 2) {
          worst = std::max(worst, std::abs(r.at(i, j, k) - ramp_hu(p)));
          ++inside;
        } else if (jj < -2 || jj > v.dims.y() + 1) {
          EXPECT_EQ(r.at(i, j, k), -1024) << i << " " << j << " " << k;
          ++outside;
        }
      }
  EXPECT_LE(worst, 1.0);
  EXPECT_GT(inside, 20 * 10 * 10);
  EXPECT_GT(outside, 20 * 5);
  // Without the resampling (ITK's series reader) row j of slice 9 would be 5.2 rows off:
  // the ramp's 5 HU/mm along y would miss by 18 HU.
}

TEST(Dicom, SeveralSeriesInOneFolder) {
  TempDir dir;
  const VolumeI16 small = phantom({6, 5, 4}, axial_direction());
  const VolumeI16 large = phantom({6, 5, 7}, axial_direction());
  // A sagittal series with more slices: not the default (a head CT is read axial).
  Eigen::Matrix3d sagittal;
  sagittal.col(0) = Eigen::Vector3d::UnitZ();
  sagittal.col(1) = -Eigen::Vector3d::UnitY();
  sagittal.col(2) = Eigen::Vector3d::UnitX();
  const VolumeI16 side = phantom({6, 5, 9}, sagittal);
  volume::write_dicom_series(dir / "mixed", small, {.series_description = "small", .file_prefix = "A"});
  volume::write_dicom_series(dir / "mixed", large, {.series_description = "large", .file_prefix = "B"});
  volume::write_dicom_series(dir / "mixed", side, {.series_description = "side", .file_prefix = "C"});
  shuffle_names(dir / "mixed", 4);
  const std::vector<volume::SeriesSummary> list = volume::list_dicom_series(dir / "mixed");
  ASSERT_EQ(list.size(), 3u);
  std::map<std::string, volume::SeriesSummary> by_description;
  for (const auto& s : list) by_description[s.description] = s;
  ASSERT_EQ(by_description.size(), 3u);
  EXPECT_EQ(by_description["small"].files, 4);
  EXPECT_EQ(by_description["large"].files, 7);
  EXPECT_EQ(by_description["side"].files, 9);
  EXPECT_EQ(by_description["large"].orientation, "axial");
  EXPECT_EQ(by_description["side"].orientation, "sagittal");
  EXPECT_EQ(by_description["large"].modality, "CT");
  EXPECT_EQ(by_description["large"].rows, 5);
  EXPECT_EQ(by_description["large"].cols, 6);
  EXPECT_TRUE(by_description["large"].is_default);
  EXPECT_FALSE(by_description["small"].is_default);
  // Default: the largest axial CT series, with a warning naming the choice.
  volume::VolumeInfo info;
  expect_same(large, volume::read_volume(dir / "mixed", {}, &info));
  EXPECT_EQ(info.series_uid, by_description["large"].uid);
  EXPECT_EQ(info.series_description, "large");
  EXPECT_EQ(info.series.size(), 3u);
  ASSERT_FALSE(info.warnings.empty());
  EXPECT_NE(info.warnings[0].find("3 series in the folder"), std::string::npos) << info.warnings[0];
  EXPECT_NE(info.warnings[0].find(info.series_uid), std::string::npos) << info.warnings[0];
  // Chosen by UID or by index.
  volume::ReadVolumeOptions o;
  o.series = by_description["small"].uid;
  expect_same(small, volume::read_volume(dir / "mixed", o, &info));
  EXPECT_EQ(info.series_description, "small");
  for (std::size_t s = 0; s < list.size(); ++s) {
    o.series = std::to_string(s);
    volume::read_volume(dir / "mixed", o, &info);
    EXPECT_EQ(info.series_uid, list[s].uid);
    EXPECT_EQ(info.files, list[s].files);
  }
  o.series = "3";
  EXPECT_NE(error_message<InvalidArgument>([&] { volume::read_volume(dir / "mixed", o); }).find("out of range"),
            std::string::npos);
  o.series = "1.2.3.4";
  std::string m = error_message<InvalidArgument>([&] { volume::read_volume(dir / "mixed", o); });
  EXPECT_NE(m.find("no series '1.2.3.4'"), std::string::npos) << m;
  EXPECT_NE(m.find(list[0].uid), std::string::npos) << m;
}

TEST(Dicom, DicomdirLayoutWithFilesWithoutExtension) {
  TempDir dir;
  const VolumeI16 v = phantom({7, 6, 5}, axial_direction());
  const VolumeI16 scout = phantom({7, 6, 2}, axial_direction());
  // As scanners write a CD: DICOMDIR at the top, images as DICOM/<series>/IM0001 (no extension).
  volume::write_dicom_series(dir / "cd" / "DICOM" / "S1", v, {.file_prefix = "IM", .file_extension = ""});
  volume::write_dicom_series(dir / "cd" / "DICOM" / "S2", scout, {.file_prefix = "IM", .file_extension = ""});
  volume::write_dicomdir(dir / "cd");
  ASSERT_TRUE(fs::exists(dir / "cd" / "DICOMDIR"));
  EXPECT_TRUE(fs::exists(dir / "cd" / "DICOM" / "S1" / "IM0000"));
  for (const fs::path& p : {dir / "cd", dir / "cd" / "DICOMDIR"}) {
    volume::VolumeInfo info;
    expect_same(v, volume::read_volume(p, {}, &info));
    EXPECT_EQ(info.files, 5);
    EXPECT_EQ(info.series.size(), 2u);
    for (const std::string& w : info.warnings) EXPECT_EQ(w.find("skipped"), std::string::npos) << w;
    EXPECT_EQ(volume::list_dicom_series(p).size(), 2u);
  }
  // One file without extension on its own.
  const VolumeI16 one = volume::read_volume(dir / "cd" / "DICOM" / "S1" / "IM0002");
  EXPECT_EQ(one.dims, Eigen::Vector3i(7, 6, 1));
}

// Real scanner data (../shared/data/ct/ge-tilt): a GE HiSpeed Dual head CT, gantry tilt 18.5
// degrees. Its 28 files share one SeriesInstanceUID and series number but come in two slice
// thicknesses (14 x 4 mm at the skull base, 14 x 7 mm above): ITK's GDCMSeriesFileNames with
// series details splits them into "2 series"; read together (one series) they run from skull
// base to vertex with gaps 1.08 (where the parts meet) to 7.0 mm.
TEST(Dicom, GeHiSpeedTiltedTwoSliceThicknesses) {
  const fs::path data = "../shared/data/ct/ge-tilt";
  if (!fs::exists(data)) GTEST_SKIP() << "../shared/data/ct/ge-tilt not found";
  const std::vector<volume::SeriesSummary> list = volume::list_dicom_series(data);
  ASSERT_EQ(list.size(), 1u);
  int files = 0;
  for (const auto& s : list) {
    files += s.files;
    EXPECT_EQ(s.modality, "CT");
    EXPECT_EQ(s.rows, 512);
    EXPECT_EQ(s.cols, 512);
    EXPECT_NEAR(s.tilt_deg, 18.5, 0.1) << s.uid;
  }
  EXPECT_EQ(files, 28);
  volume::VolumeInfo info;
  const VolumeI16 r = volume::read_volume(data, {}, &info);
  EXPECT_TRUE(info.resampled);
  EXPECT_NEAR(info.tilt_deg, 18.5, 0.1);
  EXPECT_EQ(info.series.size(), 1u);
  EXPECT_EQ(info.files, 28);
  EXPECT_FALSE(info.series_uid.empty());
  EXPECT_NEAR(info.min_gap_mm, 1.08, 0.01);
  EXPECT_NEAR(info.max_gap_mm, 7.0, 0.01);
  // Two thicknesses (4 mm at the skull base, 7 mm above), no missing slice: no gap is 3x the median.
  EXPECT_EQ(info.large_gap_slices, 0);
  // A regular grid: orthonormal axes, in-plane spacing kept, the smallest gap along the normal.
  EXPECT_LT((r.direction.transpose() * r.direction - Eigen::Matrix3d::Identity()).norm(), 1e-6);
  EXPECT_NEAR(r.spacing_mm.x(), 0.488, 1e-3);
  EXPECT_NEAR(r.spacing_mm.y(), 0.488, 1e-3);
  EXPECT_NEAR(r.spacing_mm.z(), std::max(info.min_gap_mm, 0.4882812), 1e-4);
  EXPECT_EQ(r.dims.x(), 512);
  EXPECT_GT(r.dims.y(), 512);  // the tilt's shift widens the footprint union
  // Plausible HU: mostly air around the head, some bone.
  std::size_t air = 0, bone = 0;
  for (std::int16_t x : r.voxels) {
    air += x < -900;
    bone += x > 700;
  }
  EXPECT_GT(air, r.voxels.size() / 4);
  EXPECT_GT(bone, std::size_t{10000});
}

}  // namespace
