// io::write_skinned_glb: how targets are stored (dense, sparse, no data), the skin's nodes and
// inverse bind matrices, and clear errors on inconsistent input.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cstring>

#include "sculptor/core/error.hpp"
#include "sculptor/core/primitives.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "support/test_support.hpp"

namespace sculptor::io {
namespace {

using test::error_message;
using test::TempDir;

// Two icospheres; the second follows joint 1, the first blends. Target "bump" moves 3 of the
// first sphere's vertices (sparse), "all" every vertex of both (dense); "only_b" is on b alone.
GlbSkinnedMesh two_spheres() {
  GlbSkinnedMesh s;
  for (int p = 0; p < 2; ++p) {
    GlbPart part;
    part.name = p == 0 ? "a" : "b";
    part.mesh = icosphere_mesh(2, 20.0, Eigen::Vector3d(40.0 * p, 0, 0));
    const Eigen::Index n = part.mesh.V.rows();
    part.joint_weights.resize(n, 2);
    part.joint_weights.col(1).setConstant(p == 0 ? 0.25 : 1.0);
    part.joint_weights.col(0) = 1.0 - part.joint_weights.col(1).array();
    Eigen::MatrixX3d bump = Eigen::MatrixX3d::Zero(n, 3);
    if (p == 0) bump.topRows(3).setConstant(1.5);
    part.morph_targets.push_back({"bump", bump, 0.5});
    part.morph_targets.push_back({"all", Eigen::MatrixX3d::Constant(n, 3, 2.0), 0.0});
    if (p == 1)
      part.morph_targets.push_back({"only_b", Eigen::MatrixX3d::Constant(n, 3, 1.0), 0.0});
    s.parts.push_back(std::move(part));
  }
  GlbJoint root;
  root.name = "root";
  root.bind_position = Eigen::Vector3d(0, 10, 0);
  root.translation = root.bind_position;
  GlbJoint child;
  child.name = "child";
  child.parent = 0;
  child.bind_position = Eigen::Vector3d(20, 10, 0);
  child.translation = Eigen::Vector3d(20, 0, 0);
  child.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()));
  s.joints = {root, child};
  s.extras_json = R"({"note": "test", "n": [1, 2.5]})";
  return s;
}

TEST(GlbSkin, TargetsByNameSparseAndEmptyAccessors) {
  TempDir tmp;
  write_skinned_glb(tmp / "s.glb", two_spheres());
  tinygltf::TinyGLTF loader;
  tinygltf::Model g;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, (tmp / "s.glb").string())) << err;
  ASSERT_EQ(g.meshes.size(), 1u);
  const tinygltf::Mesh& mesh = g.meshes[0];
  ASSERT_EQ(mesh.primitives.size(), 2u);
  EXPECT_EQ(mesh.weights, (std::vector<double>{0.5, 0.0, 0.0}));
  EXPECT_EQ(mesh.extras.Get("targetNames").Get(2).Get<std::string>(), "only_b");
  EXPECT_EQ(mesh.extras.Get("note").Get<std::string>(), "test");
  auto accessor = [&](int prim, int target) -> const tinygltf::Accessor& {
    return g.accessors.at(static_cast<std::size_t>(mesh.primitives[static_cast<std::size_t>(prim)]
                                                       .targets.at(static_cast<std::size_t>(target))
                                                       .at("POSITION")));
  };
  EXPECT_TRUE(accessor(0, 0).sparse.isSparse);  // bump on a: 3 vertices
  EXPECT_EQ(accessor(0, 0).sparse.count, 3);
  EXPECT_EQ(accessor(0, 0).bufferView, -1);
  EXPECT_EQ(accessor(0, 0).maxValues[0], static_cast<double>(0.0015f));  // metres, float
  EXPECT_DOUBLE_EQ(accessor(0, 0).minValues[0], 0.0);     // the zeros count for min/max
  EXPECT_GE(accessor(0, 1).bufferView, 0);                // all: dense
  EXPECT_FALSE(accessor(0, 1).sparse.isSparse);
  EXPECT_EQ(accessor(1, 0).bufferView, -1);  // bump on b: zero, no data
  EXPECT_FALSE(accessor(1, 0).sparse.isSparse);
  EXPECT_EQ(accessor(0, 2).bufferView, -1);  // only_b on a: zero, no data
  // Nodes: joints first, the mesh node last; inverse bind = translation by -bind (metres).
  ASSERT_EQ(g.nodes.size(), 3u);
  EXPECT_EQ(g.nodes[0].children, std::vector<int>{1});
  EXPECT_EQ(g.nodes[1].rotation.size(), 4u);
  EXPECT_TRUE(g.nodes[0].rotation.empty());
  EXPECT_EQ(g.nodes[2].skin, 0);
  EXPECT_EQ(g.scenes[0].nodes, (std::vector<int>{0, 2}));
  const tinygltf::Accessor& ibm =
      g.accessors.at(static_cast<std::size_t>(g.skins[0].inverseBindMatrices));
  const tinygltf::BufferView& view = g.bufferViews.at(static_cast<std::size_t>(ibm.bufferView));
  float m[32];
  std::memcpy(m, g.buffers[0].data.data() + view.byteOffset, sizeof m);
  EXPECT_FLOAT_EQ(m[16 + 12], -0.02f);
  EXPECT_FLOAT_EQ(m[16 + 13], -0.01f);
  EXPECT_FLOAT_EQ(m[15], 1.0f);
  // JOINTS_0 of b (jaw only): joint 1 in slot 0, the unused slots joint 0.
  const tinygltf::Accessor& joints =
      g.accessors.at(static_cast<std::size_t>(mesh.primitives[1].attributes.at("JOINTS_0")));
  const unsigned char* j = g.buffers[0].data.data() +
                           g.bufferViews.at(static_cast<std::size_t>(joints.bufferView)).byteOffset;
  EXPECT_EQ(j[0], 1);
  EXPECT_EQ(j[1], 0);
}

TEST(GlbSkin, RefusesInconsistentInput) {
  TempDir tmp;
  auto message = [&](GlbSkinnedMesh s) {
    return error_message<InvalidArgument>([&] { write_skinned_glb(tmp / "bad.glb", s); });
  };
  GlbSkinnedMesh s = two_spheres();
  s.parts[0].joint_weights(4, 0) = 0.5;  // sums to 0.75
  EXPECT_NE(message(s).find("vertex 4: joint weights sum to 0.75"), std::string::npos)
      << message(s);
  s = two_spheres();
  s.parts[1].joint_weights.conservativeResize(Eigen::NoChange, 1);
  EXPECT_NE(message(s).find("part 'b' has joint_weights"), std::string::npos) << message(s);
  s = two_spheres();
  s.joints[1].parent = -1;
  EXPECT_NE(message(s).find("2 root joints"), std::string::npos) << message(s);
  s = two_spheres();
  s.joints[0].parent = 1;
  EXPECT_NE(message(s).find("expected -1 or an earlier joint"), std::string::npos) << message(s);
  s = two_spheres();
  s.parts[1].morph_targets[0].weight = 0.25;
  EXPECT_NE(message(s).find("'bump' has default weight 0.25 on part 'b'"), std::string::npos)
      << message(s);
  s = two_spheres();
  s.extras_json = "[1, 2]";
  EXPECT_NE(message(s).find("extras_json must be a JSON object"), std::string::npos) << message(s);
  s.extras_json = "{";
  EXPECT_NE(message(s).find("extras_json is not JSON"), std::string::npos) << message(s);
  s = two_spheres();
  s.joints.resize(5, s.joints[1]);
  EXPECT_NE(message(s).find("5 joints, expected 1..4"), std::string::npos) << message(s);
  EXPECT_FALSE(std::filesystem::exists(tmp / "bad.glb"));
}

}  // namespace
}  // namespace sculptor::io
