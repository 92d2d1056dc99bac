// Corrupted mesh files: for every format, hundreds of truncated, byte-flipped and header-edited
// variants of a valid file. Each must either throw sculptor::Error or give a valid mesh (indices
// in range, coordinates finite); nothing may crash, hang or throw anything else.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "support/test_support.hpp"

namespace sculptor::io {
namespace {
namespace fs = std::filesystem;

using test::corrupt_variants;
using test::Edits;

void expect_valid_mesh(const TriMesh& m, const std::string& what) {
  ASSERT_TRUE(m.V.allFinite()) << what;
  if (m.F.rows() > 0) {
    ASSERT_GE(m.F.minCoeff(), 0) << what;
    ASSERT_LT(m.F.maxCoeff(), m.V.rows()) << what;
  }
  for (const auto& [attr, idx] : {std::pair{m.UV.rows(), &m.F_uv}, std::pair{m.N.rows(), &m.F_n}}) {
    if (idx->rows() == 0) continue;
    ASSERT_EQ(idx->rows(), m.F.rows()) << what;
    ASSERT_GE(idx->minCoeff(), 0) << what;
    ASSERT_LT(idx->maxCoeff(), attr) << what;
  }
  ASSERT_TRUE(m.UV.allFinite() && m.N.allFinite()) << what;
  ASSERT_TRUE(m.colors.rows() == 0 || m.colors.rows() == m.V.rows()) << what;
  for (const auto& [name, values] : m.vertex_scalars) {
    ASSERT_EQ(values.size(), m.V.rows()) << what << " scalar " << name;
    ASSERT_TRUE(values.allFinite()) << what << " scalar " << name;
  }
  for (const FaceGroup& g : m.groups) {
    ASSERT_TRUE(g.first_face >= 0 && g.face_count > 0 && g.first_face + g.face_count <= m.F.rows())
        << what;
  }
}

// Runs `read` on every variant; returns how many were exercised.
int fuzz(const std::vector<std::string>& variants, const std::string& extension,
         const std::function<TriMesh(const fs::path&)>& read) {
  test::TempDir dir("sculptor_mesh_fuzz");
  int exercised = 0, accepted = 0;
  for (std::size_t i = 0; i < variants.size(); ++i) {
    const fs::path path = dir.path() / fmt::format("v{}{}", i, extension);
    std::ofstream(path, std::ios::binary) << variants[i];
    const std::string what =
        fmt::format("{} ({} bytes)", path.filename().string(), variants[i].size());
    try {
      const TriMesh m = read(path);
      expect_valid_mesh(m, what);
      ++accepted;
    } catch (const Error&) {
      // A clear rejection is a pass.
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << " threw a non-sculptor exception: " << e.what();
    }
    ++exercised;
    fs::remove(path);
  }
  EXPECT_GT(accepted, 0) << "no variant was accepted; the base file itself may be unreadable";
  std::cout << extension << ": " << exercised << " variants, " << accepted
            << " read as valid meshes, " << exercised - accepted
            << " rejected with sculptor::Error\n";
  return exercised;
}

// A 5x5-vertex grid, bumped so that coordinates are not round.
TriMesh make_grid() {
  TriMesh m;
  const int n = 5;
  m.V.resize(n * n, 3);
  m.UV.resize(n * n, 2);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      m.V.row(i * n + j) << i * 10.0 / 3.0, j * 10.0 / 7.0, std::sin(i + 0.5 * j);
      m.UV.row(i * n + j) << i / (n - 1.0), j / (n - 1.0);
    }
  }
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < n; ++i) {
    for (int j = 0; j + 1 < n; ++j) {
      const int a = i * n + j;
      m.F.row(f++) << a, a + n, a + 1;
      m.F.row(f++) << a + 1, a + n, a + n + 1;
    }
  }
  m.N = Eigen::MatrixX3d::Zero(n * n, 3);
  m.N.col(2).setOnes();
  m.colors = MatrixX3u8::Constant(n * n, 3, 200);
  m.vertex_scalars["quality"] = Eigen::VectorXd::LinSpaced(n * n, 0.0, 1.0);
  m.groups = {{"left", 0, 12}, {"right", 16, 16}};
  return m;
}

std::string file_bytes(const std::function<void(const fs::path&)>& write, const std::string& ext) {
  test::TempDir dir("sculptor_mesh_fuzz");
  const fs::path path = dir.path() / ("base" + ext);
  write(path);
  return read_file_bytes(path);
}

Edits count_edits(const std::string& prefix, long long n) {
  Edits e;
  for (const char* v : {"0", "1", "-1", "abc", "99999999999", "2147483648", "4294967295",
                        "18446744073709551615", "1e3"}) {
    e.emplace_back(prefix + std::to_string(n), prefix + v);
  }
  for (long long v : {n - 1, n + 1, 2 * n})
    e.emplace_back(prefix + std::to_string(n), prefix + std::to_string(v));
  return e;
}

const Edits kNumberEdits = {{" 1", " nan"}, {" 1", " inf"}, {" 1", " -inf"}, {" 1", " 1e999"},
                            {" 2", " +"},   {" 3", " 3."},  {" 0", " -0x1"}, {"\n", "\r\n"},
                            {"\n", "\n\n"}, {" ", "\t"},    {" ", "  "},     {"\n", ""}};

Edits operator+(Edits a, const Edits& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(MeshFuzz, Obj) {
  const TriMesh grid = make_grid();
  const std::string base = file_bytes([&](const fs::path& p) { write_obj(p, grid); }, ".obj");
  const Edits edits = kNumberEdits + Edits{{"f 1/", "f 0/"},    {"f 1/", "f 99999999999/"},
                                           {"f 1/", "f -999/"}, {"f 1/", "f -1/"},
                                           {"/1 ", "/0 "},      {"/1 ", "/ "},
                                           {"/1 ", "// "},      {"v ", "v nan "},
                                           {"v ", "v 1 "},      {"vt ", "vt inf "},
                                           {"vn ", "vn x "},    {"g ", "g\n"},
                                           {"g left", "o"},     {"f ", "f 1 "},
                                           {"f ", "l "},        {"f ", "#f "},
                                           {"v ", "vt "},       {"vt ", "v "},
                                           {"/", "//"},         {"\nf", "\nf 5/5/5"}};
  const auto variants = corrupt_variants(base, edits, 1);
  EXPECT_GE(fuzz(variants, ".obj", read_obj), 200);
}

void fuzz_ply(PlyEncoding enc, std::uint32_t seed) {
  const TriMesh grid = make_grid();
  const std::string base = file_bytes([&](const fs::path& p) { write_ply(p, grid, enc); }, ".ply");
  const Edits edits =
      count_edits("element vertex ", 25) + count_edits("element face ", 32) + kNumberEdits +
      Edits{{"format ascii", "format binary_little_endian"},
            {"format binary_little_endian", "format binary_big_endian"},
            {"format binary_little_endian", "format ascii"},
            {"format binary_big_endian", "format binary_little_endian"},
            {" 1.0\n", " 2.0\n"},
            {"ply\n", "plx\n"},
            {"property double x", "property float x"},
            {"property double x", "property list uchar int x"},
            {"property double x", "property double q"},
            {"property double y\n", ""},
            {"property uchar red", "property int red"},
            {"property double quality", "property list uint double quality"},
            {"property list uchar int", "property list int int"},
            {"property list uchar int", "property list uchar double"},
            {"property list uchar int", "property list uchar uchar"},
            {"property list uchar int", "property list float int"},
            {"vertex_indices", "vertex_idx"},
            {"end_header\n", "end_header"},
            {"end_header", "end_headr"},
            {"element face", "element junk 3\nproperty list uint uint j\nelement face"},
            {"element face", "element junk 99999999999\nelement face"},
            {"element face", "element vertex 5\nproperty float x\nelement face"},
            {"comment", "bogus"},
            {"\x03", "\xff"},
            {"\x03", "\x02"},
            {"\x03", std::string(1, '\0')}};
  const auto variants = corrupt_variants(base, edits, seed);
  EXPECT_GE(fuzz(variants, ".ply", read_ply), 200);
}

TEST(MeshFuzz, PlyAscii) {
  fuzz_ply(PlyEncoding::Ascii, 2);
}
TEST(MeshFuzz, PlyBinaryLittleEndian) {
  fuzz_ply(PlyEncoding::BinaryLittleEndian, 3);
}
TEST(MeshFuzz, PlyBinaryBigEndian) {
  fuzz_ply(PlyEncoding::BinaryBigEndian, 4);
}

TEST(MeshFuzz, StlAscii) {
  const TriMesh grid = make_grid();
  const std::string base =
      file_bytes([&](const fs::path& p) { write_stl(p, grid, false); }, ".stl");
  const Edits edits = kNumberEdits + Edits{{"vertex ", "vertex nan "},
                                           {"vertex ", "vertex 1e999 "},
                                           {"vertex ", "vertex x "},
                                           {"vertex ", "vertex 1 "},
                                           {"    endloop\n", ""},
                                           {"outer loop", "outer"},
                                           {"solid", "solidx"},
                                           {"solid", "SOLID"},
                                           {"endsolid", "end"},
                                           {"endfacet\n", ""},
                                           {"facet normal", "facet"},
                                           {"      vertex", "vertex 0 0 0\nvertex"},
                                           {"solid sculptor\n", ""},
                                           {"endsolid sculptor\n", ""},
                                           {"outer loop", "outer loop\nvertex"}};
  const auto variants = corrupt_variants(base, edits, 5);
  EXPECT_GE(fuzz(variants, ".stl", read_stl), 200);
}

TEST(MeshFuzz, StlBinary) {
  const TriMesh grid = make_grid();
  const std::string base = file_bytes([&](const fs::path& p) { write_stl(p, grid, true); }, ".stl");
  std::vector<std::string> variants = corrupt_variants(base, {}, 6);
  // The triangle count at bytes 80..83, with and without a matching size.
  const auto with_count = [&](std::uint32_t n, std::size_t size) {
    std::string v = base;
    std::memcpy(v.data() + 80, &n, 4);
    v.resize(size, '\0');
    return v;
  };
  for (std::uint32_t n :
       {0u, 1u, 31u, 33u, 64u, 0x7fffffffu, 0x80000000u, 4000000000u, 0xffffffffu}) {
    variants.push_back(with_count(n, base.size()));
    variants.push_back(with_count(n, 84 + 50 * static_cast<std::size_t>(std::min(n, 40u))));
  }
  std::string solid = base;
  solid.replace(0, 6, "solid ");
  variants.push_back(solid);
  variants.push_back(solid.substr(0, solid.size() - 50));
  variants.push_back(base + std::string(50, '\0'));
  variants.push_back(base + "x");
  // A NaN coordinate in the first corner of triangle 3.
  std::string nan = base;
  const float q = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan.data() + 84 + 3 * 50 + 12, &q, 4);
  variants.push_back(nan);
  EXPECT_GE(fuzz(variants, ".stl", read_stl), 200);
}

}  // namespace
}  // namespace sculptor::io
