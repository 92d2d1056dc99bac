// The rigged GLB (model/rig_export.hpp) read back with tinygltf and skinned by the glTF rules
// (node TRS -> joint matrices x inverse bind matrices, morph targets before skinning), against
// the model's own forward pass: as the file opens, and with the jaw, a shape and a trait weight
// moved by a consumer (joints moved by extras.sculptor.jointOffsets, Pose weights = R - I).
#include "sculptor/model/rig_export.hpp"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <cstring>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/model/random_model.hpp"
#include "support/test_support.hpp"

namespace sculptor {
namespace {

using test::TempDir;

SculptorModel small_model() {
  RandomModelOptions o;
  o.mandible_rows = 8, o.mandible_cols = 9;
  o.maxilla_rows = 9, o.maxilla_cols = 10;
  o.face_rows = 10, o.face_cols = 11;
  o.num_shape = 6, o.num_trait = 3, o.num_expression = 4;
  o.seed = 5;
  SculptorModel m = make_random_model(o);
  m.expression_names = {"jawOpen", "smile_L", "smile_R", "pucker"};
  return m;
}

ModelParams some_params() {
  ModelParams p;
  p.shape = Eigen::VectorXf::LinSpaced(6, -1.2f, 0.9f);
  p.trait.resize(3);
  p.trait << 0.5f, -0.7f, 1.1f;
  p.expression.resize(4);  // a dynamic vector: GCC 12 warns falsely on Vector4f here
  p.expression << 0.6f, 0.0f, 0.2f, -0.3f;
  p.global_rot = Eigen::Vector3f(0.05f, -0.1f, 0.02f);
  p.jaw_rot = Eigen::Vector3f(0.25f, 0.03f, -0.02f);
  p.jaw_trans = Eigen::Vector3f(0.4f, -1.0f, 1.5f);
  p.transl = Eigen::Vector3f(3.0f, -2.0f, 10.0f);
  return p;
}

// An accessor's elements as doubles (dense, without a buffer view = zeros, or sparse).
std::vector<double> read_accessor(const tinygltf::Model& g, int index) {
  const tinygltf::Accessor& a = g.accessors.at(static_cast<std::size_t>(index));
  const int comps = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
  std::vector<double> out(a.count * static_cast<std::size_t>(comps), 0.0);
  auto element = [&](const tinygltf::BufferView& view, std::size_t offset, int type,
                     std::size_t i) {
    const unsigned char* p = g.buffers[0].data.data() + view.byteOffset + offset;
    if (type == TINYGLTF_COMPONENT_TYPE_FLOAT) {
      float f;
      std::memcpy(&f, p + 4 * i, 4);
      return static_cast<double>(f);
    }
    if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
      std::uint32_t u;
      std::memcpy(&u, p + 4 * i, 4);
      return static_cast<double>(u);
    }
    EXPECT_EQ(type, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE);
    return static_cast<double>(p[i]);
  };
  if (a.bufferView >= 0) {
    const tinygltf::BufferView& view = g.bufferViews.at(static_cast<std::size_t>(a.bufferView));
    for (std::size_t i = 0; i < out.size(); ++i)
      out[i] = element(view, a.byteOffset, a.componentType, i);
  }
  if (a.sparse.isSparse) {
    const auto& iv = g.bufferViews.at(static_cast<std::size_t>(a.sparse.indices.bufferView));
    const auto& vv = g.bufferViews.at(static_cast<std::size_t>(a.sparse.values.bufferView));
    for (int k = 0; k < a.sparse.count; ++k) {
      const auto at = static_cast<std::size_t>(element(iv, 0, a.sparse.indices.componentType, k));
      for (int c = 0; c < comps; ++c)
        out[at * comps + c] =
            element(vv, 0, a.componentType, static_cast<std::size_t>(k * comps + c));
    }
  }
  return out;
}

Eigen::Matrix4d node_matrix(const tinygltf::Node& n) {
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3)
    T.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4)
    T.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]));
  return T.matrix();
}

// What a glTF viewer draws: every primitive of the skinned mesh, morphed by `weights` and
// skinned by the joints' `locals` (node matrices), in model millimetres, model vertex order.
Eigen::MatrixX3d gltf_skinned(const tinygltf::Model& g, const std::vector<double>& weights,
                              const std::vector<Eigen::Matrix4d>& locals,
                              const std::vector<Eigen::Vector3d>& binds_m) {
  const tinygltf::Skin& skin = g.skins.at(0);
  std::vector<Eigen::Matrix4d> global(skin.joints.size());
  for (std::size_t j = 0; j < skin.joints.size(); ++j) {
    int parent = -1;
    for (std::size_t i = 0; i < j; ++i)
      for (int c : g.nodes[static_cast<std::size_t>(skin.joints[i])].children)
        if (c == skin.joints[j]) parent = static_cast<int>(i);
    global[j] = parent < 0 ? locals[j]
                           : Eigen::Matrix4d(global[static_cast<std::size_t>(parent)] * locals[j]);
  }
  const std::vector<double> ibm = read_accessor(g, skin.inverseBindMatrices);
  std::vector<Eigen::Matrix4d> joint_matrix(global.size());
  for (std::size_t j = 0; j < global.size(); ++j) {
    Eigen::Matrix4d inv = Eigen::Map<const Eigen::Matrix4d>(ibm.data() + 16 * j);
    if (!binds_m.empty()) {  // a consumer that moved the bind joints recomputes them
      inv.setIdentity();
      inv.block<3, 1>(0, 3) = -binds_m[j];
    }
    joint_matrix[j] = global[j] * inv;
  }
  std::vector<Eigen::Vector3d> out;
  for (const tinygltf::Primitive& prim : g.meshes.at(0).primitives) {
    const std::vector<double> X = read_accessor(g, prim.attributes.at("POSITION"));
    std::vector<double> morphed = X;
    for (std::size_t t = 0; t < prim.targets.size(); ++t) {
      const std::vector<double> d = read_accessor(g, prim.targets[t].at("POSITION"));
      for (std::size_t i = 0; i < X.size(); ++i) morphed[i] += weights[t] * d[i];
    }
    const std::vector<double> J = read_accessor(g, prim.attributes.at("JOINTS_0"));
    const std::vector<double> W = read_accessor(g, prim.attributes.at("WEIGHTS_0"));
    for (std::size_t v = 0; v < X.size() / 3; ++v) {
      Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
      for (int s = 0; s < 4; ++s)
        M += W[4 * v + s] * joint_matrix[static_cast<std::size_t>(J[4 * v + s])];
      out.push_back(
          (M * Eigen::Vector4d(morphed[3 * v], morphed[3 * v + 1], morphed[3 * v + 2], 1.0))
              .head<3>() *
          1000.0);
    }
  }
  Eigen::MatrixX3d V(static_cast<Eigen::Index>(out.size()), 3);
  for (std::size_t i = 0; i < out.size(); ++i)
    V.row(static_cast<Eigen::Index>(i)) = out[i].transpose();
  return V;
}

double max_difference(const Eigen::MatrixX3d& a, const VerticesF& b) {
  return (a - b.cast<double>()).cwiseAbs().maxCoeff();
}

tinygltf::Model load(const std::filesystem::path& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model g;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, path.string())) << err;
  return g;
}

TEST(RigExport, NamesTargetsJointsAndWeights) {
  const SculptorModel m = small_model();
  TempDir tmp;
  RigExportOptions o;
  o.num_shape = 4;
  write_rigged_glb(tmp / "head.glb", m, some_params(), o);
  const tinygltf::Model g = load(tmp / "head.glb");
  ASSERT_EQ(g.meshes.size(), 1u);
  ASSERT_EQ(g.skins.size(), 1u);
  const tinygltf::Mesh& mesh = g.meshes[0];
  EXPECT_EQ(mesh.primitives.size(), m.parts.size());
  const tinygltf::Value& names = mesh.extras.Get("targetNames");
  ASSERT_TRUE(names.IsArray());
  std::vector<std::string> expected = {
      "Shape000", "Shape001",       "Shape002",       "Shape003",       "Trait000",     "Trait001",
      "Trait002", "Exp000_jawOpen", "Exp001_smile_L", "Exp002_smile_R", "Exp003_pucker"};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) expected.push_back(pose_target_name(r, c));
  ASSERT_EQ(names.ArrayLen(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i)
    EXPECT_EQ(names.Get(static_cast<int>(i)).Get<std::string>(), expected[i]);
  for (const tinygltf::Primitive& p : mesh.primitives) EXPECT_EQ(p.targets.size(), expected.size());
  EXPECT_EQ(mesh.weights.size(), expected.size());
  EXPECT_NEAR(mesh.weights[0], -1.2, 1e-6);  // default weights = the coefficients
  EXPECT_EQ(g.nodes.at(0).name, "root");
  EXPECT_EQ(g.nodes.at(1).name, "jaw");
  EXPECT_EQ(g.nodes.at(0).children, std::vector<int>{1});
  EXPECT_EQ(g.nodes.at(2).skin, 0);
  // The bone parts' expression targets hold no data.
  const int mandible_exp = mesh.primitives[0].targets[7].at("POSITION");
  EXPECT_EQ(g.accessors.at(static_cast<std::size_t>(mandible_exp)).bufferView, -1);
  EXPECT_FALSE(g.accessors.at(static_cast<std::size_t>(mandible_exp)).sparse.isSparse);
  // Weights are the model's W: the maxilla (part 1) follows the root only.
  const std::vector<double> W = read_accessor(g, mesh.primitives[1].attributes.at("WEIGHTS_0"));
  for (std::size_t v = 0; v < W.size() / 4; ++v) ASSERT_NEAR(W[4 * v] + W[4 * v + 1], 1.0, 1e-7);
  const tinygltf::Value& sc = mesh.extras.Get("sculptor");
  EXPECT_TRUE(sc.Get("jointOffsets").Has("Trait002"));
  EXPECT_FALSE(sc.Get("jointOffsets").Has("Shape004"));  // not a target

  // No Pose targets on request; unknown counts and non-PNG textures are refused.
  o.pose_correctives = false;
  o.num_shape = -1;
  const io::GlbSkinnedMesh rig = rigged_head(m, some_params(), o);
  EXPECT_EQ(rig.parts[0].morph_targets.size(), 6u + 3u + 4u);
  o.num_trait = -2;
  EXPECT_THROW(rigged_head(m, some_params(), o), InvalidArgument);
  o.num_trait = -1;
  o.face_texture_png = "not a png";
  EXPECT_THROW(rigged_head(m, some_params(), o), InvalidArgument);
  ModelParams too_long = some_params();
  too_long.shape = Eigen::VectorXf::Ones(7);
  EXPECT_THROW(rigged_head(m, too_long, {}), InvalidArgument);
}

// Largest difference between glTF skinning of the file and the model's forward pass: 1.9e-5 mm
// measured as loaded, 1.5e-5 mm re-posed (float32 in both); bound 1e-3 mm (50x margin).
TEST(RigExport, GltfSkinningEqualsTheForwardPass) {
  const SculptorModel m = small_model();
  TempDir tmp;
  const ModelParams p = some_params();
  RigExportOptions o;
  o.num_shape = 4;  // shape 4, 5 are baked into the bind mesh
  write_rigged_glb(tmp / "head.glb", m, p, o);
  const tinygltf::Model g = load(tmp / "head.glb");
  std::vector<Eigen::Matrix4d> locals = {node_matrix(g.nodes[0]), node_matrix(g.nodes[1])};
  const double as_loaded =
      max_difference(gltf_skinned(g, g.meshes[0].weights, locals, {}), evaluate(m, p));
  EXPECT_LT(as_loaded, 1e-3);

  // A consumer moves Shape001 and Trait000, opens the jaw further, and sets Pose = R - I.
  ModelParams q = p;
  q.shape(1) += 0.8f;
  q.trait(0) -= 1.5f;
  q.jaw_rot = Eigen::Vector3f(0.35f, -0.04f, 0.05f);
  q.jaw_trans = Eigen::Vector3f(-0.3f, 0.5f, 2.0f);
  std::vector<double> w = g.meshes[0].weights;
  w[1] += 0.8;
  w[4] -= 1.5;
  const Eigen::Matrix3d R = rodrigues(q.jaw_rot.cast<double>());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) w[11 + 3 * r + c] = R(r, c) - (r == c ? 1.0 : 0.0);
  // Bind joints J = bindJoints + sum of (w - w_default) jointOffsets; the nodes as the rig says.
  const tinygltf::Value& sc = g.meshes[0].extras.Get("sculptor");
  std::vector<Eigen::Vector3d> J(2);
  for (int j = 0; j < 2; ++j)
    for (int c = 0; c < 3; ++c) {
      J[static_cast<std::size_t>(j)](c) =
          sc.Get("bindJoints").Get(j).Get(c).GetNumberAsDouble() +
          0.8 * sc.Get("jointOffsets").Get("Shape001").Get(j).Get(c).GetNumberAsDouble() -
          1.5 * sc.Get("jointOffsets").Get("Trait000").Get(j).Get(c).GetNumberAsDouble();
    }
  Eigen::Affine3d root = Eigen::Affine3d::Identity(), jaw = Eigen::Affine3d::Identity();
  root.translate(J[0] + q.transl.cast<double>() * 1e-3)
      .rotate(rodrigues(q.global_rot.cast<double>()));
  jaw.translate(J[1] - J[0] + q.jaw_trans.cast<double>() * 1e-3).rotate(R);
  locals = {root.matrix(), jaw.matrix()};
  const double reposed = max_difference(gltf_skinned(g, w, locals, J), evaluate(m, q));
  EXPECT_LT(reposed, 1e-3);
  // Without moving the joints, the shape change shows as a jaw offset (the check has teeth).
  EXPECT_GT(max_difference(gltf_skinned(g, w, locals, {}), evaluate(m, q)), 10 * reposed);
  RecordProperty("as_loaded_mm", std::to_string(as_loaded));
  RecordProperty("reposed_mm", std::to_string(reposed));
  std::printf("rig: as loaded %.3g mm, re-posed %.3g mm\n", as_loaded, reposed);
}

}  // namespace
}  // namespace sculptor
