// DICOM series: written with volume::write_dicom_series (GDCM), read back with read_volume
// (ITK + GDCM). File names are shuffled so that name order differs from position order.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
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

TEST(Dicom, MixedDuplicateAndUnevenSeriesGiveClearErrors) {
  TempDir dir;
  const VolumeI16 v = phantom({6, 5, 4}, axial_direction());
  // Two series in one folder.
  volume::write_dicom_series(dir / "mixed", v, {.file_prefix = "A"});
  volume::write_dicom_series(dir / "mixed", v, {.file_prefix = "B"});
  std::string m = error_message<FormatError>([&] { volume::read_volume(dir / "mixed"); });
  EXPECT_NE(m.find("mixed DICOM series (2 series"), std::string::npos) << m;
  EXPECT_NE(m.find("mixed"), std::string::npos) << m;
  // One series, every position twice (the same series UID written twice).
  volume::DicomSeriesOptions o;
  o.series_uid = "1.2.826.0.1.3680043.2.1125.1.42";
  o.study_uid = "1.2.826.0.1.3680043.2.1125.1.43";
  o.file_prefix = "A";
  volume::write_dicom_series(dir / "dup", v, o);
  o.file_prefix = "B";
  volume::write_dicom_series(dir / "dup", v, o);
  m = error_message<FormatError>([&] { volume::read_volume(dir / "dup"); });
  EXPECT_NE(m.find("duplicate slice position"), std::string::npos) << m;
  // One series with a slice missing: uneven positions.
  volume::write_dicom_series(dir / "gap", phantom({6, 5, 6}, axial_direction()));
  fs::remove(dir / "gap" / "CT0003.dcm");
  m = error_message<FormatError>([&] { volume::read_volume(dir / "gap"); });
  EXPECT_NE(m.find("uneven slice spacing"), std::string::npos) << m;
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
  // A stray non-DICOM file in the folder.
  write_bytes_atomic(dir / "cut" / "CT0002.dcm", bytes);
  write_bytes_atomic(dir / "cut" / "notes.txt", "scanned on Monday\n");
  m = error_message<FormatError>([&] { volume::read_volume(dir / "cut"); });
  EXPECT_NE(m.find("notes.txt"), std::string::npos) << m;
  // Bad input to the writer.
  EXPECT_NE(error_message<InvalidArgument>([&] { volume::write_dicom_series(dir / "e", VolumeI16{}); }).find("empty"),
            std::string::npos);
  VolumeI16 big = v;
  big.voxels[3] = 32000;  // 32000 + 1024 does not fit int16
  EXPECT_NE(error_message<NumericalError>([&] { volume::write_dicom_series(dir / "big", big); }).find("int16"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "big"));
}

}  // namespace
