#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <stb/stb_image_write.h>

#include "sculptor/core/file.hpp"
#include "sculptor/io/volume_io.hpp"
#include "sculptor/volume/read_volume.hpp"
#include "support/test_support.hpp"

namespace {

using namespace sculptor;
using sculptor::test::error_message;
using sculptor::test::TempDir;
namespace fs = std::filesystem;

const fs::path kData = "../shared/data/ct";

VolumeI16 ramp(Eigen::Vector3i dims) {
  VolumeI16 v;
  v.dims = dims;
  v.spacing_mm = {0.5, 0.75, 1.25};
  v.origin_mm = {-10, 20, 30};
  v.direction = axial_direction();
  v.voxels.resize(v.num_voxels());
  for (std::size_t i = 0; i < v.voxels.size(); ++i)
    v.voxels[i] = static_cast<std::int16_t>(static_cast<int>(i % 3000) - 1000);
  return v;
}

void expect_same(const VolumeI16& a, const VolumeI16& b) {
  EXPECT_EQ(a.dims, b.dims);
  EXPECT_LT((a.spacing_mm - b.spacing_mm).norm(), 1e-5);
  EXPECT_LT((a.origin_mm - b.origin_mm).norm(), 1e-4) << b.origin_mm.transpose();
  EXPECT_LT((a.direction - b.direction).norm(), 1e-6) << b.direction;
  EXPECT_EQ(a.voxels, b.voxels);
}

TEST(ReadVolume, ModelFromLpsIsTheInverseOfTheWritersFrame) {
  EXPECT_LT((volume::model_from_lps() * io::lps_from_model() - Eigen::Matrix3d::Identity()).norm(),
            1e-12);
}

TEST(ReadVolume, NiftiAndNrrdRoundTripKeepFrameAndValues) {
  TempDir dir;
  const VolumeI16 v = ramp({7, 5, 4});
  for (const char* name : {"a.nii", "a.nii.gz", "a.nrrd"}) {
    io::write_volume(dir / name, v);
    volume::VolumeInfo info;
    const VolumeI16 r = volume::read_volume(dir / name, {}, &info);
    SCOPED_TRACE(name);
    expect_same(v, r);
  }
}

TEST(ReadVolume, MetaImageDetached) {
  TempDir dir;
  const VolumeI16 v = ramp({6, 4, 3});
  // LPS frame: axial direction in LPS is the identity.
  write_bytes_atomic(dir / "a.mhd",
                     "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = "
                     "False\nTransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = -10 -30 20\n"
                     "ElementSpacing = 0.5 0.75 1.25\nDimSize = 6 4 3\nElementType = MET_SHORT\n"
                     "ElementDataFile = a.raw\n");
  write_bytes_atomic(dir / "a.raw", std::string_view(reinterpret_cast<const char*>(v.voxels.data()),
                                                     v.voxels.size() * 2));
  expect_same(v, volume::read_volume(dir / "a.mhd"));
  // Truncated data file: a clear error naming the file.
  write_bytes_atomic(dir / "a.raw", std::string(100, '\0'));
  const std::string m = error_message<FormatError>([&] { volume::read_volume(dir / "a.mhd"); });
  EXPECT_NE(m.find("a.mhd"), std::string::npos) << m;
}

std::string nrrd_header(const std::string& sizes, const std::string& spacings) {
  return "NRRD0004\ntype: short\ndimension: 3\nsizes: " + sizes + "\nspacings: " + spacings +
         "\nendian: little\nencoding: raw\ndata file: a.raw\n";
}

TEST(ReadVolume, BadHeadersGiveClearErrors) {
  TempDir dir;
  write_bytes_atomic(dir / "a.raw", std::string(2 * 4 * 4 * 4, '\0'));
  write_bytes_atomic(dir / "zero.nhdr", nrrd_header("4 4 4", "1 0 1"));
  EXPECT_NE(error_message<FormatError>([&] { volume::read_volume(dir / "zero.nhdr"); }).find("spacing"),
            std::string::npos);
  write_bytes_atomic(dir / "huge.nhdr", nrrd_header("4096 4096 4096", "1 1 1"));
  EXPECT_NE(error_message<FormatError>([&] { volume::read_volume(dir / "huge.nhdr"); }).find("GiB"),
            std::string::npos);
  write_bytes_atomic(dir / "short.nhdr", nrrd_header("8 8 8", "1 1 1"));
  EXPECT_NE(error_message<FormatError>([&] { volume::read_volume(dir / "short.nhdr"); }).find("short.nhdr"),
            std::string::npos);
  {  // gzip NIfTI and plain NIfTI cut in their voxel data
    VolumeI16 v;
    v.dims = {16, 16, 16};
    v.voxels.assign(v.num_voxels(), 7);
    for (const char* name : {"cut.nii.gz", "cut.nii"}) {
      io::write_volume(dir / name, v);
      const std::string bytes = read_file_bytes(dir / name);
      write_bytes_atomic(dir / name, bytes.substr(0, bytes.size() * 2 / 3));
      EXPECT_NE(error_message<FormatError>([&] { volume::read_volume(dir / name); }).find(name), std::string::npos)
          << name;
    }
  }
  write_bytes_atomic(dir / "garbage.nii", std::string(400, 'x'));
  EXPECT_NE(error_message<FormatError>([&] { volume::read_volume(dir / "garbage.nii"); }).find("garbage.nii"),
            std::string::npos);
  EXPECT_NE(error_message<InvalidArgument>([&] { volume::read_volume(dir / "a.raw"); }).find("extension"),
            std::string::npos);
  EXPECT_NE(error_message<IoError>([&] { volume::read_volume(dir / "missing.nii"); }).find("missing.nii"),
            std::string::npos);
  fs::create_directories(dir / "emptydir");
  EXPECT_NE(error_message<FormatError>([&] { volume::read_volume(dir / "emptydir"); }).find("DICOM"),
            std::string::npos);
}

TEST(ReadVolume, PngStackNeedsSpacingAndMapsTheWindow) {
  TempDir dir;
  fs::create_directories(dir / "stack");
  for (int k = 0; k < 12; ++k) {  // names sort naturally: 2 before 10
    const std::vector<std::uint8_t> gray(5 * 4, static_cast<std::uint8_t>(20 * k));
    const std::string name = (dir / "stack" / ("slice" + std::to_string(k) + ".png")).string();
    ASSERT_NE(stbi_write_png(name.c_str(), 5, 4, 1, gray.data(), 5), 0);
  }
  EXPECT_NE(error_message<InvalidArgument>([&] { volume::read_volume(dir / "stack"); }).find("--spacing"),
            std::string::npos);
  volume::ReadVolumeOptions o;
  o.spacing_mm = {0.5, 0.5, 2.0};
  volume::VolumeInfo info;
  const VolumeI16 v = volume::read_volume(dir / "stack", o, &info);
  EXPECT_EQ(v.dims, Eigen::Vector3i(5, 4, 12));
  EXPECT_EQ(info.files, 12);
  EXPECT_EQ(v.spacing_mm, o.spacing_mm);
  for (int k = 0; k < 12; ++k)  // HU = -1000 + value / 255 * 3000
    EXPECT_NEAR(v.at(2, 1, k), -1000 + 20 * k / 255.0 * 3000, 12.0) << k;
  EXPECT_LT((v.direction - axial_direction()).norm(), 1e-12);
}

TEST(ReadVolume, RealHeadsDetachedNrrdBothEndians) {
  if (!fs::exists(kData / "cthead/CThead.nhdr")) GTEST_SKIP() << kData << " absent";
  const VolumeI16 a = volume::read_volume(kData / "cthead/CThead.nhdr");
  EXPECT_EQ(a.dims, Eigen::Vector3i(256, 256, 113));
  EXPECT_EQ(a.spacing_mm, Eigen::Vector3d(1, 1, 2));
  const auto [lo, hi] = std::minmax_element(a.voxels.begin(), a.voxels.end());
  // Big-endian shorts read with the wrong byte order would show values near +-32000.
  EXPECT_GE(*lo, -2000);
  EXPECT_LE(*hi, 4000);
  const VolumeI16 b = volume::read_volume(kData / "headsq/headsq_64x64x93.nhdr");
  EXPECT_EQ(b.dims, Eigen::Vector3i(64, 64, 93));
  const auto [lo2, hi2] = std::minmax_element(b.voxels.begin(), b.voxels.end());
  EXPECT_GE(*lo2, -2000);
  EXPECT_LE(*hi2, 5000);
}

}  // namespace
