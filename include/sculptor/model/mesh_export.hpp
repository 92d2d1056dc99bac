#pragma once
// Turning evaluated vertices into per-part meshes and files.
#include <filesystem>
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor {

// The model's parts as meshes, with vertices taken from `vertices` (3V floats, model order).
std::vector<TriMesh> part_meshes(const SculptorModel& model, const float* vertices);

// Part `part` of the model as a GLB part: its mesh from `vertices` (3V floats, model order), the
// face's UV layout, bone ivory for the skull parts and a skin tone for the face, or, with
// face_texture_png, the face textured (white base colour times the image).
io::GlbPart glb_part(const SculptorModel& model, int part, const float* vertices,
                     const std::string& face_texture_png = {});

// The face part carries the model's UV layout when it has one.
// Writes each part as DIR/<part>.<ext>, or for GLB one DIR/head.glb with a node per part.
// With face_texture_png (PNG bytes of A(alpha)), the face is textured: OBJ gets face.obj with
// `mtllib face.mtl`, face.mtl (map_Kd) and face_albedo.png; GLB embeds the image as the face
// material's baseColorTexture. PLY and STL cannot carry a texture (InvalidArgument).
void write_part_meshes(const std::filesystem::path& dir, const SculptorModel& model,
                       const float* vertices, io::MeshFormat format,
                       const std::string& face_texture_png = {});

}  // namespace sculptor
