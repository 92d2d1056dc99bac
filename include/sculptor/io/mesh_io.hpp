#pragma once
// Mesh files: OBJ, PLY (ASCII, binary LE/BE), STL (ASCII, binary) read and write; GLB write.
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"

namespace sculptor::io {

enum class MeshFormat { Obj, Ply, Stl, Glb };
enum class PlyEncoding { Ascii, BinaryLittleEndian, BinaryBigEndian };

// By extension (case-insensitive); throws InvalidArgument naming the path otherwise.
MeshFormat mesh_format_from_path(const std::filesystem::path& path);
MeshFormat mesh_format_from_name(const std::string& name);  // "obj", "ply", "stl", "glb"

// Reads OBJ/PLY/STL by extension. Polygons are fan-triangulated. Throws FormatError naming the
// file, the line or element, what was found and what was expected.
TriMesh read_mesh(const std::filesystem::path& path);
// Writes by extension, atomically (temp file + rename). GLB writes one node.
void write_mesh(const std::filesystem::path& path, const TriMesh& mesh);

TriMesh read_obj(const std::filesystem::path& path);
// With a material library (a file name beside the OBJ), writes `mtllib` and `usemtl` lines.
void write_obj(const std::filesystem::path& path, const TriMesh& mesh,
               const std::string& mtllib = "", const std::string& material = "");
TriMesh read_ply(const std::filesystem::path& path);
void write_ply(const std::filesystem::path& path, const TriMesh& mesh,
               PlyEncoding encoding = PlyEncoding::BinaryLittleEndian);
TriMesh read_stl(const std::filesystem::path& path);  // duplicate corners are merged
void write_stl(const std::filesystem::path& path, const TriMesh& mesh, bool binary = true);

// glTF 2.0 binary: one node (and mesh) per part, optional morph targets (vertex offsets).
// Units: our meshes are in millimetres and glTF is in metres, so positions and offsets are
// scaled by 0.001; the model frame (+Y up, +Z out of the face) is glTF's, so no rotation.
// Writes float32 POSITION (with min/max), unit NORMAL (the mesh's per-vertex N, else
// area-weighted face normals), TEXCOORD_0 only for per-vertex UVs (v flipped to glTF's
// top-down convention), uint32 indices, a PBR material from base_color, and morph targets as
// POSITION displacements named in mesh.extras.targetNames.
struct GlbMorphTarget {
  std::string name;
  Eigen::MatrixX3d offsets;  // same rows as the part's V
};
struct GlbPart {
  std::string name;
  TriMesh mesh;
  std::vector<GlbMorphTarget> morph_targets;
  Eigen::Vector4d base_color{0.8, 0.8, 0.8, 1.0};  // RGBA, linear
  // PNG file bytes embedded as the material's baseColorTexture (needs per-vertex UVs); the
  // base colour factor then multiplies it, so set base_color to white for the texture as is.
  std::string base_color_png;
};
void write_glb(const std::filesystem::path& path, const std::vector<GlbPart>& parts);

}  // namespace sculptor::io
