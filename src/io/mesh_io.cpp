// Dispatch by file extension to the per-format readers and writers.
#include "sculptor/io/mesh_io.hpp"

#include <algorithm>
#include <cctype>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace fs = std::filesystem;

MeshFormat mesh_format_from_name(const std::string& name) {
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (lower == "obj") return MeshFormat::Obj;
  if (lower == "ply") return MeshFormat::Ply;
  if (lower == "stl") return MeshFormat::Stl;
  if (lower == "glb") return MeshFormat::Glb;
  throw InvalidArgument(
      fmt::format("mesh format '{}' is unknown, expected obj, ply, stl or glb", name));
}

MeshFormat mesh_format_from_path(const fs::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == "obj") return MeshFormat::Obj;
  if (ext == "ply") return MeshFormat::Ply;
  if (ext == "stl") return MeshFormat::Stl;
  if (ext == "glb") return MeshFormat::Glb;
  throw InvalidArgument(
      fmt::format("{}: extension '{}' names no mesh format, expected .obj, .ply, .stl or .glb",
                  path.string(), ext));
}

TriMesh read_mesh(const fs::path& path) {
  switch (mesh_format_from_path(path)) {
    case MeshFormat::Obj:
      return read_obj(path);
    case MeshFormat::Ply:
      return read_ply(path);
    case MeshFormat::Stl:
      return read_stl(path);
    case MeshFormat::Glb:
      break;
  }
  throw InvalidArgument(fmt::format(
      "{}: reading GLB is not supported (GLB is an export format here), expected .obj, .ply or "
      ".stl",
      path.string()));
}

void write_mesh(const fs::path& path, const TriMesh& mesh) {
  switch (mesh_format_from_path(path)) {
    case MeshFormat::Obj:
      write_obj(path, mesh);
      return;
    case MeshFormat::Ply:
      write_ply(path, mesh);
      return;
    case MeshFormat::Stl:
      write_stl(path, mesh);
      return;
    case MeshFormat::Glb: {
      GlbPart part;
      part.name = path.stem().string();
      part.mesh = mesh;
      write_glb(path, {part});
      return;
    }
  }
}

}  // namespace sculptor::io
