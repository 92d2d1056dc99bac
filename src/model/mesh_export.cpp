#include "sculptor/model/mesh_export.hpp"

#include "sculptor/core/error.hpp"

namespace sculptor {

std::vector<TriMesh> part_meshes(const SculptorModel& model, const float* vertices) {
  std::vector<TriMesh> meshes;
  for (const ModelPart& p : model.parts) {
    TriMesh mesh;
    mesh.V = Eigen::Map<const VerticesF>(vertices + 3 * static_cast<std::ptrdiff_t>(p.first_vertex),
                                         p.num_vertices, 3)
                 .cast<double>();
    mesh.F = p.faces;
    meshes.push_back(std::move(mesh));
  }
  return meshes;
}

void write_part_meshes(const std::filesystem::path& dir, const SculptorModel& model,
                       const float* vertices, io::MeshFormat format) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create folder: {}", dir.string(), ec.message());
  std::vector<TriMesh> meshes = part_meshes(model, vertices);
  if (format == io::MeshFormat::Glb) {
    std::vector<io::GlbPart> parts;
    for (std::size_t i = 0; i < meshes.size(); ++i) {
      io::GlbPart part;
      part.name = model.parts[i].name;
      part.mesh = std::move(meshes[i]);
      // Bone ivory for the skull parts, a skin tone for the face.
      part.base_color = part.name == "face" ? Eigen::Vector4d(0.80, 0.60, 0.50, 1.0)
                                            : Eigen::Vector4d(0.90, 0.87, 0.78, 1.0);
      parts.push_back(std::move(part));
    }
    io::write_glb(dir / "head.glb", parts);
    return;
  }
  const char* ext = format == io::MeshFormat::Obj   ? ".obj"
                    : format == io::MeshFormat::Ply ? ".ply"
                                                    : ".stl";
  for (std::size_t i = 0; i < meshes.size(); ++i)
    io::write_mesh(dir / (model.parts[i].name + ext), meshes[i]);
}

}  // namespace sculptor
