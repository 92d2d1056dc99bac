// Mesh files: bit-exact round trips for every format, hand-written files that exercise the
// parsers' corners, clear errors on bad input, GLB read back with tinygltf, and real meshes from
// ../shared/data when present.
#include "sculptor/io/mesh_io.hpp"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <random>
#include <string>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/primitives.hpp"
#include "support/test_support.hpp"

namespace sculptor::io {
namespace {
namespace fs = std::filesystem;

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// Icosphere of radius 80 mm around a non-round centre, so coordinates use all 53 mantissa bits.
TriMesh make_icosphere(int subdivisions) {
  return icosphere_mesh(subdivisions, 80.0,
                        Eigen::Vector3d(1.0 / 3.0, -std::numbers::pi, std::exp(1.0)));
}

// Adds every optional attribute: per-vertex normals, colours, UVs and scalars.
TriMesh with_vertex_attributes(TriMesh mesh) {
  const Eigen::Index n = mesh.V.rows();
  mesh.N.resize(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) mesh.N.row(i) = mesh.V.row(i) / mesh.V.row(i).norm();
  mesh.UV.resize(n, 2);
  mesh.colors.resize(n, 3);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (Eigen::Index i = 0; i < n; ++i) {
    mesh.UV.row(i) << u(rng), u(rng);
    for (int c = 0; c < 3; ++c) mesh.colors(i, c) = static_cast<std::uint8_t>(rng() % 256);
  }
  mesh.vertex_scalars["quality"] = Eigen::VectorXd::Random(n);
  mesh.vertex_scalars["thickness_mm"] = Eigen::VectorXd::Random(n) * 1e-7;
  return mesh;
}

using sculptor::test::error_message;

TriMesh float_positions(const TriMesh& mesh) {
  TriMesh out;
  out.V = mesh.V.cast<float>().cast<double>();
  out.F = mesh.F;
  return out;
}

// Every face's corners land on the same positions (the test for formats that re-index).
void expect_same_triangles(const TriMesh& a, const TriMesh& b) {
  ASSERT_EQ(a.F.rows(), b.F.rows());
  for (Eigen::Index f = 0; f < a.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(a.V.row(a.F(f, c)), b.V.row(b.F(f, c))) << "face " << f << " corner " << c;
    }
  }
}

TEST(MeshIo, ObjRoundTripIsBitExactWithCornerAttributesAndGroups) {
  test::TempDir dir("sculptor_mesh_io");
  TriMesh mesh = make_icosphere(2);
  // UVs with their own count and per-corner indices (a seam), normals likewise.
  mesh.UV = Eigen::MatrixX2d::Random(mesh.V.rows() + 17, 2);
  mesh.F_uv = mesh.F.array() + 5;
  mesh.N = Eigen::MatrixX3d::Random(mesh.V.rows() / 2, 3);
  mesh.F_n = mesh.F.unaryExpr([&](int i) { return i % static_cast<int>(mesh.V.rows() / 2); });
  mesh.groups = {{"skull", 0, 100}, {"mandible jaw", 120, 60}, {"teeth", 180, 40}};
  const fs::path path = dir / "ico.obj";
  write_obj(path, mesh);
  const TriMesh back = read_obj(path);
  EXPECT_EQ(back.V, mesh.V);
  EXPECT_EQ(back.F, mesh.F);
  EXPECT_EQ(back.UV, mesh.UV);
  EXPECT_EQ(back.F_uv, mesh.F_uv);
  EXPECT_EQ(back.N, mesh.N);
  EXPECT_EQ(back.F_n, mesh.F_n);
  ASSERT_EQ(back.groups.size(), mesh.groups.size());
  for (std::size_t g = 0; g < mesh.groups.size(); ++g) {
    EXPECT_EQ(back.groups[g].name, mesh.groups[g].name);
    EXPECT_EQ(back.groups[g].first_face, mesh.groups[g].first_face);
    EXPECT_EQ(back.groups[g].face_count, mesh.groups[g].face_count);
  }
}

TEST(MeshIo, ObjPerVertexUvsAreIndexedLikeFaces) {
  test::TempDir dir("sculptor_mesh_io");
  TriMesh mesh = with_vertex_attributes(make_icosphere(1));
  write_obj(dir / "v.obj", mesh);
  const TriMesh back = read_obj(dir / "v.obj");
  EXPECT_EQ(back.V, mesh.V);
  EXPECT_EQ(back.UV, mesh.UV);
  EXPECT_EQ(back.F_uv, mesh.F);
  EXPECT_EQ(back.N, mesh.N);
  EXPECT_EQ(back.F_n, mesh.F);
}

TEST(MeshIo, ObjReadsPolygonsRelativeIndicesGroupsAndComments) {
  test::TempDir dir("sculptor_mesh_io");
  const fs::path path = dir / "poly.obj";
  write_text(path,
             "# a comment\r\n"
             "mtllib x.mtl\n"
             "v 0 0 0\nv 1 0 0 1.0\nv 1 1 0\nv 0 1 0\nv +0.5 2 -0e0\n"
             "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5\n"
             "vn 0 0 1\n"
             "o first\n"
             "f 1/1 2/2 3/3 4/4   # a quad, two triangles\n"
             "g second part\n"
             "usemtl skin\n"
             "f -5/-5 -4/-4 -3/-3 -2/-2 -1/-1\n"
             "g\n"
             "f 1/1 3/3 5/5\n");
  const TriMesh m = read_obj(path);
  ASSERT_EQ(m.V.rows(), 5);
  EXPECT_EQ(m.V(4, 0), 0.5);
  EXPECT_TRUE(std::signbit(m.V(4, 2)));
  ASSERT_EQ(m.F.rows(), 2 + 3 + 1);
  EXPECT_EQ(m.F.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(m.F.row(1), Eigen::RowVector3i(0, 2, 3));
  EXPECT_EQ(m.F.row(4), Eigen::RowVector3i(0, 3, 4));  // fan of the pentagon
  EXPECT_EQ(m.F_uv, m.F);
  EXPECT_EQ(m.UV(4, 1), 0.0);
  EXPECT_EQ(m.N.rows(), 0);  // normals are declared but no face uses them
  ASSERT_EQ(m.groups.size(), 2u);
  EXPECT_EQ(m.groups[0].name, "first");
  EXPECT_EQ(m.groups[0].face_count, 2);
  EXPECT_EQ(m.groups[1].name, "second part");
  EXPECT_EQ(m.groups[1].first_face, 2);
  EXPECT_EQ(m.groups[1].face_count, 3);

  write_text(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\nvn 0 0 1\n");
  EXPECT_NE(error_message([&] { read_obj(path); }).find("line 4"), std::string::npos);
}

TEST(MeshIo, ObjErrorsNameFileLineAndWhatWasExpected) {
  test::TempDir dir("sculptor_mesh_io");
  const fs::path path = dir / "bad.obj";
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {tri + "f 1 2 4\n", "line 4: face vertex index 4 is out of range"},
      {tri + "f 0 1 2\n", "index 0 is out of range"},
      {tri + "f 1 2 -4\n", "index -4 is out of range"},
      {tri + "f 1 2\n", "face has 2 corners, expected at least 3"},
      {"v 0 nan 0\n", "line 1: vertex 1 component 2 is 'nan', expected a finite number"},
      {"v 0 0 1e999\n", "expected a number"},
      {"v 0 0\n", "vertex has 2 numbers, expected at least 3"},
      {tri + "vt 0 0\nf 1/1 2 3\n", "mixes index forms"},
      {tri + "f 1 2 x\n", "expected an integer"},
  };
  for (const auto& [text, expected] : cases) {
    write_text(path, text);
    const std::string msg = error_message([&] { read_obj(path); });
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(expected), std::string::npos) << "got: " << msg << "\nwanted: " << expected;
  }
}

TEST(MeshIo, PlyRoundTripIsBitExactInEveryEncoding) {
  test::TempDir dir("sculptor_mesh_io");
  const TriMesh mesh = with_vertex_attributes(make_icosphere(2));
  for (const auto enc :
       {PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian}) {
    const fs::path path = dir / ("m" + std::to_string(static_cast<int>(enc)) + ".ply");
    write_ply(path, mesh, enc);
    const TriMesh back = read_ply(path);
    EXPECT_EQ(back.V, mesh.V);
    EXPECT_EQ(back.F, mesh.F);
    EXPECT_EQ(back.N, mesh.N);
    EXPECT_EQ(back.F_n.rows(), 0);
    EXPECT_EQ(back.UV, mesh.UV);
    EXPECT_EQ(back.colors, mesh.colors);
    EXPECT_EQ(back.vertex_scalars, mesh.vertex_scalars);
  }
}

// A big-endian file as other tools write it: float positions, mixed scalar types, an unknown
// element with a list before the vertices, int counts, uint indices, a quad.
TEST(MeshIo, PlyReadsForeignBinaryBigEndian) {
  test::TempDir dir("sculptor_mesh_io");
  std::string s =
      "ply\r\nformat binary_big_endian 1.0\r\ncomment made by hand\r\n"
      "element material 2\r\nproperty list uchar float rgba\r\n"
      "element vertex 4\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
      "property int label\r\nproperty double confidence\r\nproperty list uchar uchar junk\r\n"
      "element face 1\r\nproperty uchar flags\r\nproperty list int uint vertex_index\r\n"
      "end_header\r\n";
  const auto be = [&](auto v) {
    char b[sizeof(v)];
    std::memcpy(b, &v, sizeof(v));
    std::reverse(b, b + sizeof(v));
    s.append(b, sizeof(v));
  };
  s += '\x02';
  be(1.0f);
  be(2.0f);
  s += '\x00';
  const float xyz[4][3] = {{0, 0, 0}, {1.5f, 0, 0}, {1.5f, 2.25f, 0}, {0, 2.25f, -1}};
  for (int i = 0; i < 4; ++i) {
    for (float c : xyz[i]) be(c);
    be(std::int32_t{-i});
    be(0.125 * i);
    s += '\x01';
    s += '\x7f';
  }
  s += '\x05';
  be(std::int32_t{4});
  for (std::uint32_t i : {0u, 1u, 2u, 3u}) be(i);
  write_text(dir / "be.ply", s);
  const TriMesh m = read_ply(dir / "be.ply");
  ASSERT_EQ(m.V.rows(), 4);
  EXPECT_EQ(m.V(2, 1), 2.25);
  EXPECT_EQ(m.V(3, 2), -1.0);
  ASSERT_EQ(m.F.rows(), 2);
  EXPECT_EQ(m.F.row(1), Eigen::RowVector3i(0, 2, 3));
  ASSERT_EQ(m.vertex_scalars.count("label"), 1u);
  EXPECT_EQ(m.vertex_scalars.at("label")[3], -3.0);
  EXPECT_EQ(m.vertex_scalars.at("confidence")[2], 0.25);
  EXPECT_EQ(m.vertex_scalars.count("junk"), 0u);
}

TEST(MeshIo, PlyRejectsCountsTheFileCannotHold) {
  test::TempDir dir("sculptor_mesh_io");
  const fs::path path = dir / "huge.ply";
  write_text(path,
             "ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\n"
             "property float y\nproperty float z\nend_header\n0 0 0\n");
  EXPECT_NE(error_message([&] { read_ply(path); }).find("declares 99999999999 items"),
            std::string::npos);
  write_text(path,
             "ply\nformat binary_little_endian 1.0\nelement face 4294967295\n"
             "property list uint int vertex_indices\nend_header\n\xff\xff\xff\xff");
  EXPECT_NE(error_message([&] { read_ply(path); }).find("declares"), std::string::npos);
  write_text(path,
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
             "end_header\n0 0 0\n3 0 0 1\n");
  EXPECT_NE(error_message([&] { read_ply(path); }).find("face 0 corner 2 is vertex 1"),
            std::string::npos);
  write_text(path,
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
             "property float z\nend_header\n0 inf 0\n");
  EXPECT_NE(error_message([&] { read_ply(path); }).find("vertex 0 property 'y' is inf"),
            std::string::npos);
  write_text(path, "ply\nformat ascii 1.0\nelement blob 99999999999\nend_header\n");
  EXPECT_EQ(read_ply(path).V.rows(), 0);  // an element without properties holds no bytes
}

TEST(MeshIo, StlRoundTripGivesTheSameTrianglesAfterMerging) {
  test::TempDir dir("sculptor_mesh_io");
  TriMesh mesh = make_icosphere(2);
  // Binary STL stores float32: use float-representable positions to compare exactly.
  const TriMesh as_float = float_positions(mesh);
  write_stl(dir / "b.stl", as_float, true);
  const TriMesh b = read_stl(dir / "b.stl");
  EXPECT_EQ(b.V.rows(), mesh.V.rows());
  expect_same_triangles(as_float, b);
  // Ascii STL carries shortest round-trip doubles, so full precision survives.
  write_stl(dir / "a.stl", mesh, false);
  const TriMesh a = read_stl(dir / "a.stl");
  EXPECT_EQ(a.V.rows(), mesh.V.rows());
  expect_same_triangles(mesh, a);
  // Vertices come in first-use order, so re-reading the ascii file gives the same arrays.
  write_stl(dir / "a2.stl", a, false);
  const TriMesh a2 = read_stl(dir / "a2.stl");
  EXPECT_EQ(a2.V, a.V);
  EXPECT_EQ(a2.F, a.F);
}

TEST(MeshIo, StlBinaryWhoseHeaderSaysSolidIsStillBinary) {
  test::TempDir dir("sculptor_mesh_io");
  const TriMesh mesh = make_icosphere(0);
  write_stl(dir / "s.stl", float_positions(mesh), true);
  std::string bytes = read_file_bytes(dir / "s.stl");
  bytes.replace(0, 12, "solid trick ");
  write_text(dir / "s.stl", bytes);
  const TriMesh m = read_stl(dir / "s.stl");
  EXPECT_EQ(m.F.rows(), 20);
  EXPECT_EQ(m.V.rows(), 12);
}

TEST(MeshIo, StlRejectsTruncatedAndHugeCounts) {
  test::TempDir dir("sculptor_mesh_io");
  std::string bytes(84, '\0');
  const std::uint32_t n = 4000000000u;
  std::memcpy(bytes.data() + 80, &n, 4);
  write_text(dir / "h.stl", bytes);
  const std::string msg = error_message([&] { read_stl(dir / "h.stl"); });
  EXPECT_NE(msg.find("declares 4000000000 triangles"), std::string::npos) << msg;
  write_text(dir / "t.stl",
             "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n");
  EXPECT_NE(error_message([&] { read_stl(dir / "t.stl"); }).find("expected 'endsolid'"),
            std::string::npos);
  write_text(dir / "n.stl",
             "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
             "vertex 1 0 nan\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n");
  EXPECT_NE(error_message([&] { read_stl(dir / "n.stl"); }).find("line 5"), std::string::npos);
}

TEST(MeshIo, StlAsciiMergesSharedCorners) {
  test::TempDir dir("sculptor_mesh_io");
  write_text(dir / "q.stl",
             "solid quad\n"
             " facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n"
             "   vertex 1 1 0\n  endloop\n endfacet\n"
             " facet normal 0 0 1\n  outer loop\n   vertex 0 0 -0\n   vertex 1 1 0\n"
             "   vertex 0 1 0\n  endloop\n endfacet\n"
             "endsolid quad\n");
  const TriMesh m = read_stl(dir / "q.stl");
  EXPECT_EQ(m.V.rows(), 4);
  EXPECT_EQ(m.F.row(1), Eigen::RowVector3i(0, 2, 3));
}

TEST(MeshIo, GlbReadsBackWithTinygltf) {
  test::TempDir dir("sculptor_mesh_io");
  GlbPart skull{"skull", with_vertex_attributes(make_icosphere(2)), {}, {0.9, 0.85, 0.7, 1.0}, {}, {}};
  skull.mesh.N.resize(0, 3);  // normals are computed
  GlbPart face{"face", make_icosphere(1), {}, {0.8, 0.6, 0.5, 0.5}, {}, {}};
  face.morph_targets = {{"smile", Eigen::MatrixX3d::Random(face.mesh.V.rows(), 3), 0.0},
                        {"jaw_open", Eigen::MatrixX3d::Random(face.mesh.V.rows(), 3) * 5.0, 0.0}};
  const fs::path path = dir / "head.glb";
  write_glb(path, {skull, face});

  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path.string())) << err;
  ASSERT_EQ(model.nodes.size(), 2u);
  EXPECT_EQ(model.nodes[0].name, "skull");
  EXPECT_EQ(model.nodes[1].name, "face");
  const GlbPart* parts[2] = {&skull, &face};
  for (int p = 0; p < 2; ++p) {
    const TriMesh& src = parts[p]->mesh;
    const tinygltf::Primitive& prim = model.meshes[model.nodes[p].mesh].primitives.at(0);
    const tinygltf::Accessor& pos = model.accessors[prim.attributes.at("POSITION")];
    ASSERT_EQ(pos.count, static_cast<std::size_t>(src.V.rows()));
    EXPECT_EQ(pos.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
    EXPECT_EQ(pos.minValues.size(), 3u);
    EXPECT_EQ(pos.maxValues.size(), 3u);
    const tinygltf::BufferView& view = model.bufferViews[pos.bufferView];
    const auto* xyz = reinterpret_cast<const float*>(model.buffers[view.buffer].data.data() +
                                                     view.byteOffset + pos.byteOffset);
    for (Eigen::Index i = 0; i < src.V.rows(); ++i) {
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(xyz[3 * i + c] * 1000.0, src.V(i, c), 1e-4);
    }
    EXPECT_EQ(model.accessors[prim.indices].count, static_cast<std::size_t>(src.F.rows() * 3));
    EXPECT_EQ(model.accessors[prim.indices].componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
    EXPECT_EQ(prim.attributes.count("NORMAL"), 1u);
    EXPECT_EQ(prim.attributes.count("TEXCOORD_0"), p == 0 ? 1u : 0u);
    EXPECT_EQ(prim.targets.size(), parts[p]->morph_targets.size());
    const auto& mat = model.materials.at(prim.material).pbrMetallicRoughness;
    EXPECT_DOUBLE_EQ(mat.baseColorFactor.at(0), parts[p]->base_color[0]);
  }
  const tinygltf::Mesh& face_mesh = model.meshes[model.nodes[1].mesh];
  ASSERT_TRUE(face_mesh.extras.Has("targetNames"));
  EXPECT_EQ(face_mesh.extras.Get("targetNames").Get(1).Get<std::string>(), "jaw_open");
  const tinygltf::Accessor& smile =
      model.accessors[face_mesh.primitives[0].targets[0].at("POSITION")];
  EXPECT_EQ(smile.count, static_cast<std::size_t>(face.mesh.V.rows()));
  EXPECT_EQ(smile.minValues.size(), 3u);
}

TEST(MeshIo, DispatchByExtension) {
  test::TempDir dir("sculptor_mesh_io");
  const TriMesh mesh = make_icosphere(1);
  for (const char* name : {"a.OBJ", "b.Ply", "c.stl", "d.glb"}) {
    write_mesh(dir / name, mesh);
    EXPECT_TRUE(fs::exists(dir / name)) << name;
  }
  EXPECT_EQ(read_mesh(dir / "a.OBJ").V, mesh.V);
  EXPECT_EQ(read_mesh(dir / "b.Ply").V, mesh.V);
  EXPECT_EQ(read_mesh(dir / "c.stl").F.rows(), mesh.F.rows());
  EXPECT_THROW(read_mesh(dir / "d.glb"), InvalidArgument);
  EXPECT_THROW(write_mesh(dir / "e.off", mesh), InvalidArgument);
  EXPECT_EQ(mesh_format_from_name("STL"), MeshFormat::Stl);
  EXPECT_THROW(mesh_format_from_name("fbx"), InvalidArgument);
}

TEST(MeshIo, InvalidMeshNeverReplacesAnExistingFile) {
  test::TempDir dir("sculptor_mesh_io");
  const fs::path path = dir / "keep.obj";
  write_text(path, "# precious\n");
  TriMesh bad = make_icosphere(0);
  bad.F(3, 1) = 12;
  for (const char* name : {"keep.obj", "keep.ply", "keep.stl", "keep.glb"}) {
    write_text(dir / name, "# precious\n");
    EXPECT_THROW(write_mesh(dir / name, bad), InvalidArgument) << name;
    EXPECT_EQ(read_file_bytes(dir / name), "# precious\n") << name;
  }
  TriMesh nan = make_icosphere(0);
  nan.V(5, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(write_obj(path, nan), InvalidArgument);
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 4u);  // no temporary left behind
}

// Real meshes from ../shared/data (see its README); skipped where the folder is absent.
TEST(MeshIo, ReadsArtisynthJaw) {
  const fs::path path = "../shared/data/skull/artisynth/dynjaw/jaw.obj";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not found (shared data absent)";
  const TriMesh m = read_obj(path);
  EXPECT_EQ(m.V.rows(), 6775);
  EXPECT_GT(m.F.rows(), 13000);
  EXPECT_TRUE(m.V.allFinite());
}

TEST(MeshIo, ReadsIctFaceKitNeutralAndRoundTripsIt) {
  const fs::path path = "../shared/data/ict-facekit/generic_neutral_mesh.obj";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not found (shared data absent)";
  const TriMesh m = read_obj(path);
  EXPECT_EQ(m.V.rows(), 26719);
  EXPECT_EQ(m.F.rows(), 548 + 25836 * 2);  // 548 triangles and 25836 quads
  EXPECT_EQ(m.UV.rows(), 28911);
  EXPECT_EQ(m.F_uv.rows(), m.F.rows());
  EXPECT_GE(m.F.minCoeff(), 0);
  EXPECT_LT(m.F.maxCoeff(), m.V.rows());
  test::TempDir dir("sculptor_mesh_io");
  write_obj(dir / "ict.obj", m);
  const TriMesh back = read_obj(dir / "ict.obj");
  EXPECT_EQ(back.V, m.V);
  EXPECT_EQ(back.F_uv, m.F_uv);
  write_ply(dir / "ict.ply", m);
  EXPECT_EQ(read_ply(dir / "ict.ply").V, m.V);
}

}  // namespace
}  // namespace sculptor::io
