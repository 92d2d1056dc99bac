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

// Writes each part as DIR/<part>.<ext>, or for GLB one DIR/head.glb with a node per part.
void write_part_meshes(const std::filesystem::path& dir, const SculptorModel& model,
                       const float* vertices, io::MeshFormat format);

}  // namespace sculptor
