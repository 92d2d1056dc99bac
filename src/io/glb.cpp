// glTF 2.0 binary (GLB) writer on tinygltf (Debian's shared libtinygltf; no implementation macro
// here). The model frame (+Y up, +Z out of the face) is glTF's frame, so only units change:
// millimetres inside, metres in glTF.
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "io/mesh_checks.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/mesh_io.hpp"

namespace sculptor::io {
namespace fs = std::filesystem;

namespace {

constexpr double kMetresPerMillimetre = 0.001;

class GltfBuilder {
 public:
  tinygltf::Model model;

  GltfBuilder() {
    model.asset.version = "2.0";
    model.asset.generator = "sculptor";
    model.buffers.emplace_back();
  }

  // Appends one accessor over a new buffer view; min/max are written for float data (the spec
  // requires them for POSITION, morph targets included).
  int add_floats(const std::vector<float>& values, int components, int type, bool bounds) {
    const int view =
        add_view(values.data(), values.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.type = type;
    a.count = values.size() / static_cast<std::size_t>(components);
    if (bounds) {
      a.minValues.assign(components, std::numeric_limits<double>::infinity());
      a.maxValues.assign(components, -std::numeric_limits<double>::infinity());
      for (std::size_t i = 0; i < values.size(); ++i) {
        const std::size_t c = i % static_cast<std::size_t>(components);
        a.minValues[c] = std::min<double>(a.minValues[c], values[i]);
        a.maxValues[c] = std::max<double>(a.maxValues[c], values[i]);
      }
    }
    model.accessors.push_back(std::move(a));
    return static_cast<int>(model.accessors.size()) - 1;
  }

  // An embedded PNG image with a texture (linear filtering, repeat) over it; returns the texture.
  int add_png_texture(const std::string& png, const std::string& name) {
    tinygltf::Image image;
    image.name = name;
    image.mimeType = "image/png";
    image.bufferView = add_view(png.data(), png.size(), 0);
    model.images.push_back(std::move(image));
    if (model.samplers.empty()) {
      tinygltf::Sampler sampler;
      sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
      sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
      sampler.wrapS = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
      sampler.wrapT = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
      model.samplers.push_back(sampler);
    }
    tinygltf::Texture texture;
    texture.name = name;
    texture.sampler = 0;
    texture.source = static_cast<int>(model.images.size()) - 1;
    model.textures.push_back(std::move(texture));
    return static_cast<int>(model.textures.size()) - 1;
  }

  int add_indices(const std::vector<std::uint32_t>& indices) {
    const int view = add_view(indices.data(), indices.size() * sizeof(std::uint32_t),
                              TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.type = TINYGLTF_TYPE_SCALAR;
    a.count = indices.size();
    model.accessors.push_back(std::move(a));
    return static_cast<int>(model.accessors.size()) - 1;
  }

 private:
  int add_view(const void* bytes, std::size_t size, int target) {
    auto& data = model.buffers[0].data;
    data.resize((data.size() + 3) / 4 * 4, 0);  // accessors must be aligned to their component
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = data.size();
    v.byteLength = size;
    if (target != 0) v.target = target;  // 0: image data, which has no target
    const auto* p = static_cast<const unsigned char*>(bytes);
    data.insert(data.end(), p, p + size);
    model.bufferViews.push_back(std::move(v));
    return static_cast<int>(model.bufferViews.size()) - 1;
  }
};

std::vector<float> scaled_rows(const Eigen::MatrixX3d& m, double scale) {
  std::vector<float> out(static_cast<std::size_t>(m.rows()) * 3);
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (int c = 0; c < 3; ++c) out[3 * i + c] = static_cast<float>(m(i, c) * scale);
  }
  return out;
}

// Unit normals, one per vertex: the mesh's own when it has them per vertex, otherwise the
// area-weighted average of face normals (the unnormalised cross product weights by area).
std::vector<float> vertex_normals(const TriMesh& mesh) {
  Eigen::MatrixX3d n;
  if (detail::has_per_vertex_normals(mesh)) {
    n = mesh.N;
  } else {
    n = Eigen::MatrixX3d::Zero(mesh.V.rows(), 3);
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0));
      const Eigen::RowVector3d fn =
          (mesh.V.row(mesh.F(f, 1)) - a).cross(mesh.V.row(mesh.F(f, 2)) - a);
      for (int c = 0; c < 3; ++c) n.row(mesh.F(f, c)) += fn;
    }
  }
  for (Eigen::Index i = 0; i < n.rows(); ++i) {
    const double len = n.row(i).norm();
    // glTF requires unit normals; an isolated or degenerate vertex gets +Z.
    if (len > 0 && std::isfinite(len))
      n.row(i) /= len;
    else
      n.row(i) = Eigen::RowVector3d(0, 0, 1);
  }
  return scaled_rows(n, 1.0);
}

void check_part(const GlbPart& part, std::size_t index, const fs::path& path) {
  detail::check_mesh_for_write(part.mesh, path);
  SCULPTOR_CHECK(part.mesh.V.rows() > 0 && part.mesh.F.rows() > 0, InvalidArgument,
                 "{}: cannot write part {} '{}': it has {} vertices and {} triangles, expected "
                 "at least one of each",
                 path.string(), index, part.name, part.mesh.V.rows(), part.mesh.F.rows());
  for (int c = 0; c < 4; ++c) {
    SCULPTOR_CHECK(part.base_color[c] >= 0.0 && part.base_color[c] <= 1.0, InvalidArgument,
                   "{}: cannot write part '{}': base_color[{}] is {}, expected 0..1", path.string(),
                   part.name, c, part.base_color[c]);
  }
  if (!part.base_color_png.empty()) {
    SCULPTOR_CHECK(detail::has_per_vertex_uvs(part.mesh), InvalidArgument,
                   "{}: cannot write part '{}' with a texture: it has no per-vertex UVs", path.string(),
                   part.name);
    SCULPTOR_CHECK(part.base_color_png.size() > 8 && part.base_color_png.compare(1, 3, "PNG") == 0,
                   InvalidArgument, "{}: cannot write part '{}': base_color_png is not PNG data",
                   path.string(), part.name);
  }
  for (const GlbMorphTarget& t : part.morph_targets) {
    SCULPTOR_CHECK(t.offsets.rows() == part.mesh.V.rows(), InvalidArgument,
                   "{}: cannot write part '{}': morph target '{}' has {} rows, expected {} (rows "
                   "of V)",
                   path.string(), part.name, t.name, t.offsets.rows(), part.mesh.V.rows());
    SCULPTOR_CHECK(t.offsets.allFinite(), InvalidArgument,
                   "{}: cannot write part '{}': morph target '{}' holds a non-finite offset",
                   path.string(), part.name, t.name);
  }
}

}  // namespace

void write_glb(const fs::path& path, const std::vector<GlbPart>& parts) {
  SCULPTOR_CHECK(!parts.empty(), InvalidArgument, "{}: cannot write a GLB without parts",
                 path.string());
  GltfBuilder b;
  tinygltf::Scene scene;
  for (std::size_t p = 0; p < parts.size(); ++p) {
    const GlbPart& part = parts[p];
    check_part(part, p, path);
    const TriMesh& m = part.mesh;

    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.attributes["POSITION"] =
        b.add_floats(scaled_rows(m.V, kMetresPerMillimetre), 3, TINYGLTF_TYPE_VEC3, true);
    prim.attributes["NORMAL"] = b.add_floats(vertex_normals(m), 3, TINYGLTF_TYPE_VEC3, false);
    // glTF attributes are per vertex; UVs indexed per corner (seams) would need split vertices,
    // which would break the one-to-one map to morph targets, so only per-vertex UVs are written.
    if (detail::has_per_vertex_uvs(m)) {
      std::vector<float> uv(static_cast<std::size_t>(m.UV.rows()) * 2);
      for (Eigen::Index i = 0; i < m.UV.rows(); ++i) {
        uv[2 * i] = static_cast<float>(m.UV(i, 0));
        uv[2 * i + 1] = static_cast<float>(1.0 - m.UV(i, 1));  // glTF's v runs top-down
      }
      prim.attributes["TEXCOORD_0"] = b.add_floats(uv, 2, TINYGLTF_TYPE_VEC2, false);
    }
    std::vector<std::uint32_t> indices(static_cast<std::size_t>(m.F.rows()) * 3);
    for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
      for (int c = 0; c < 3; ++c) indices[3 * f + c] = static_cast<std::uint32_t>(m.F(f, c));
    }
    prim.indices = b.add_indices(indices);

    tinygltf::Material mat;
    mat.name = part.name;
    mat.pbrMetallicRoughness.baseColorFactor = {part.base_color[0], part.base_color[1],
                                                part.base_color[2], part.base_color[3]};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;  // tissue and bone are dielectric
    mat.pbrMetallicRoughness.roughnessFactor = 0.6;
    mat.emissiveFactor = {0.0, 0.0, 0.0};  // tinygltf would otherwise write an empty array
    if (part.base_color[3] < 1.0) mat.alphaMode = "BLEND";
    if (!part.base_color_png.empty())
      mat.pbrMetallicRoughness.baseColorTexture.index = b.add_png_texture(part.base_color_png, part.name);
    b.model.materials.push_back(std::move(mat));
    prim.material = static_cast<int>(b.model.materials.size()) - 1;

    tinygltf::Mesh mesh;
    mesh.name = part.name;
    tinygltf::Value::Array target_names;
    for (const GlbMorphTarget& t : part.morph_targets) {
      prim.targets.push_back(
          {{"POSITION", b.add_floats(scaled_rows(t.offsets, kMetresPerMillimetre), 3,
                                     TINYGLTF_TYPE_VEC3, true)}});
      mesh.weights.push_back(0.0);
      target_names.emplace_back(t.name);
    }
    if (!part.morph_targets.empty()) {
      // Not in the glTF spec, but the convention Blender, three.js and Babylon read.
      tinygltf::Value::Object extras;
      extras["targetNames"] = tinygltf::Value(std::move(target_names));
      mesh.extras = tinygltf::Value(std::move(extras));
    }
    mesh.primitives.push_back(std::move(prim));
    b.model.meshes.push_back(std::move(mesh));

    tinygltf::Node node;
    node.name = part.name;
    node.mesh = static_cast<int>(b.model.meshes.size()) - 1;
    b.model.nodes.push_back(std::move(node));
    scene.nodes.push_back(static_cast<int>(b.model.nodes.size()) - 1);
  }
  SCULPTOR_CHECK(b.model.buffers[0].data.size() < (std::size_t{1} << 32), InvalidArgument,
                 "{}: cannot write a GLB of {} bytes of geometry, expected under 4 GiB",
                 path.string(), b.model.buffers[0].data.size());
  b.model.scenes.push_back(std::move(scene));
  b.model.defaultScene = 0;

  tinygltf::TinyGLTF gltf;
  std::ostringstream bytes;
  SCULPTOR_CHECK(gltf.WriteGltfSceneToStream(&b.model, bytes, false, true), IoError,
                 "{}: tinygltf failed to serialise the GLB", path.string());
  write_bytes_atomic(path, bytes.str());
}

}  // namespace sculptor::io
