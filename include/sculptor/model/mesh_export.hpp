#pragma once
// Turning evaluated vertices into per-part meshes and files.
#include <filesystem>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor {

// The model's parts as meshes, with vertices taken from `vertices` (3V floats, model order).
std::vector<TriMesh> part_meshes(const SculptorModel& model, const float* vertices);

// The face part carries the model's UV layout when it has one.
// Writes each part as DIR/<part>.<ext>, or for GLB one DIR/head.glb with a node per part.
// With face_texture_png (PNG bytes of A(alpha)), the face is textured: OBJ gets face.obj with
// `mtllib face.mtl`, face.mtl (map_Kd) and face_albedo.png; GLB embeds the image as the face
// material's baseColorTexture. PLY and STL cannot carry a texture (InvalidArgument).
void write_part_meshes(const std::filesystem::path& dir, const SculptorModel& model,
                       const float* vertices, io::MeshFormat format,
                       const std::string& face_texture_png = {});

}  // namespace sculptor
