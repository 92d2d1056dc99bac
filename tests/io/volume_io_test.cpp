#include "sculptor/io/volume_io.hpp"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cstring>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "support/test_support.hpp"

namespace sculptor::io {
namespace {

std::string gunzip(const std::string& gz) {
  z_stream zs{};
  EXPECT_EQ(inflateInit2(&zs, 15 + 16), Z_OK);
  std::string out(1 << 20, '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(gz.data()));
  zs.avail_in = static_cast<uInt>(gz.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  EXPECT_EQ(inflate(&zs, Z_FINISH), Z_STREAM_END);
  out.resize(zs.total_out);
  inflateEnd(&zs);
  return out;
}

VolumeI16 ramp_volume() {
  VolumeI16 v;
  v.dims = {5, 4, 3};
  v.spacing_mm = {0.48, 0.48, 1.0};
  v.origin_mm = {-10, 20, 30};
  v.direction = axial_direction();
  for (std::size_t i = 0; i < v.num_voxels(); ++i)
    v.voxels.push_back(static_cast<std::int16_t>(i * 37 - 1000));
  return v;
}

template <class T>
T get(const std::string& b, std::size_t offset) {
  T value;
  std::memcpy(&value, b.data() + offset, sizeof(T));
  return value;
}

TEST(VolumeIo, NiftiHeaderAndVoxels) {
  test::TempDir dir("sculptor_volume_io");
  const VolumeI16 v = ramp_volume();
  write_volume(dir / "a.nii.gz", v);
  const std::string b = gunzip(read_file_bytes(dir / "a.nii.gz"));
  ASSERT_EQ(b.size(), 352 + v.voxels.size() * 2);
  EXPECT_EQ(get<std::int32_t>(b, 0), 348);
  EXPECT_EQ(get<std::int16_t>(b, 42), 5);
  EXPECT_EQ(get<std::int16_t>(b, 44), 4);
  EXPECT_EQ(get<std::int16_t>(b, 46), 3);
  EXPECT_EQ(get<std::int16_t>(b, 70), 4);  // int16
  EXPECT_FLOAT_EQ(get<float>(b, 80), 0.48f);
  EXPECT_EQ(std::string(b.data() + 344, 3), "n+1");
  // sform maps voxel (i,j,k) to RAS = ras_from_model * world(i,j,k).
  const Eigen::Vector3d ijk(2, 3, 1);
  const Eigen::Vector3d expected = ras_from_model() * v.world(ijk.x(), ijk.y(), ijk.z());
  for (int r = 0; r < 3; ++r) {
    double x = get<float>(b, 280 + 16 * r + 12);
    for (int c = 0; c < 3; ++c) x += get<float>(b, 280 + 16 * r + 4 * c) * ijk(c);
    EXPECT_NEAR(x, expected(r), 1e-4) << r;
  }
  EXPECT_EQ(std::memcmp(b.data() + 352, v.voxels.data(), v.voxels.size() * 2), 0);
}

TEST(VolumeIo, NrrdHeaderAndVoxels) {
  test::TempDir dir("sculptor_volume_io");
  const VolumeI16 v = ramp_volume();
  write_volume(dir / "a.nrrd", v);
  const std::string b = read_file_bytes(dir / "a.nrrd");
  const std::size_t end = b.find("\n\n");
  ASSERT_NE(end, std::string::npos);
  const std::string header = b.substr(0, end);
  EXPECT_NE(header.find("type: short"), std::string::npos);
  EXPECT_NE(header.find("sizes: 5 4 3"), std::string::npos);
  EXPECT_NE(header.find("space: left-posterior-superior"), std::string::npos);
  // i -> L, j -> P, k -> S for an axial volume: diagonal space directions.
  EXPECT_NE(
      header.find("space directions: (0.47999999999999998,0,0) (0,0.47999999999999998,0) (0,0,1)"),
      std::string::npos)
      << header;
  EXPECT_NE(header.find("space origin: (-10,-30,20)"), std::string::npos) << header;
  const std::string voxels = gunzip(b.substr(end + 2));
  ASSERT_EQ(voxels.size(), v.voxels.size() * 2);
  EXPECT_EQ(std::memcmp(voxels.data(), v.voxels.data(), voxels.size()), 0);
}

TEST(VolumeIo, BadVolumesAndNamesAreRefusedWithoutOutput) {
  test::TempDir dir("sculptor_volume_io");
  VolumeI16 v = ramp_volume();
  v.voxels.pop_back();
  EXPECT_THROW(write_volume(dir / "a.nii", v), InvalidArgument);
  v = ramp_volume();
  v.spacing_mm.y() = 0;
  EXPECT_THROW(write_volume(dir / "b.nrrd", v), InvalidArgument);
  EXPECT_THROW(write_volume(dir / "c.mha", ramp_volume()), InvalidArgument);
  EXPECT_FALSE(std::filesystem::exists(dir / "a.nii"));
  EXPECT_FALSE(std::filesystem::exists(dir / "b.nrrd"));
}

}  // namespace
}  // namespace sculptor::io
