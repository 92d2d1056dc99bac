#include "sculptor/model/mesh_export.hpp"

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor {

std::vector<TriMesh> part_meshes(const SculptorModel& model, const float* vertices) {
  std::vector<TriMesh> meshes;
  for (const ModelPart& p : model.parts) {
    TriMesh mesh;
    mesh.V = Eigen::Map<const VerticesF>(vertices + 3 * static_cast<std::ptrdiff_t>(p.first_vertex),
                                         p.num_vertices, 3)
                 .cast<double>();
    mesh.F = p.faces;
    if (p.name == "face" && model.uv.rows() == p.num_vertices) mesh.UV = model.uv.cast<double>();
    meshes.push_back(std::move(mesh));
  }
  return meshes;
}

io::GlbPart glb_part(const SculptorModel& model, int part, const float* vertices,
                     const std::string& face_texture_png) {
  SCULPTOR_CHECK(part >= 0 && part < static_cast<int>(model.parts.size()), InvalidArgument,
                 "glb_part: part {} outside 0..{}", part, model.parts.size() - 1);
  const ModelPart& p = model.parts[static_cast<std::size_t>(part)];
  io::GlbPart out;
  out.name = p.name;
  out.mesh.V = Eigen::Map<const VerticesF>(vertices + 3 * static_cast<std::ptrdiff_t>(p.first_vertex),
                                           p.num_vertices, 3)
                   .cast<double>();
  out.mesh.F = p.faces;
  if (p.name == "face" && model.uv.rows() == p.num_vertices) out.mesh.UV = model.uv.cast<double>();
  // Bone ivory for the skull parts, a skin tone for the face (white under a texture).
  out.base_color = p.name == "face" ? Eigen::Vector4d(0.80, 0.60, 0.50, 1.0)
                                    : Eigen::Vector4d(0.90, 0.87, 0.78, 1.0);
  if (p.name == "face" && !face_texture_png.empty()) {
    out.base_color = Eigen::Vector4d::Ones();
    out.base_color_png = face_texture_png;
  }
  return out;
}

void write_part_meshes(const std::filesystem::path& dir, const SculptorModel& model,
                       const float* vertices, io::MeshFormat format,
                       const std::string& face_texture_png) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create folder: {}", dir.string(), ec.message());
  const bool textured = !face_texture_png.empty();
  if (textured) {
    SCULPTOR_CHECK(format == io::MeshFormat::Obj || format == io::MeshFormat::Glb, InvalidArgument,
                   "{}: a textured face needs OBJ (+ MTL + PNG) or GLB, not PLY/STL",
                   dir.string());
    const int fp = model.find_part("face");
    SCULPTOR_CHECK(fp >= 0 && model.uv.rows() == model.parts[static_cast<std::size_t>(fp)].num_vertices,
                   InvalidArgument, "{}: model '{}' has no face UV layout for a texture",
                   dir.string(), model.name);
  }
  if (format == io::MeshFormat::Glb) {
    std::vector<io::GlbPart> parts;
    for (std::size_t i = 0; i < model.parts.size(); ++i)
      parts.push_back(glb_part(model, static_cast<int>(i), vertices, face_texture_png));
    io::write_glb(dir / "head.glb", parts);
    return;
  }
  std::vector<TriMesh> meshes = part_meshes(model, vertices);
  const char* ext = format == io::MeshFormat::Obj   ? ".obj"
                    : format == io::MeshFormat::Ply ? ".ply"
                                                    : ".stl";
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    const std::string& name = model.parts[i].name;
    if (name == "face" && textured) {
      // The PNG first, so that the MTL and OBJ never name a file that is not there.
      write_bytes_atomic(dir / "face_albedo.png", face_texture_png);
      write_bytes_atomic(dir / "face.mtl",
                         "# sculptor appearance A(alpha)\nnewmtl skin\nKa 0 0 0\nKd 1 1 1\n"
                         "Ks 0 0 0\nd 1\nillum 1\nmap_Kd face_albedo.png\n");
      io::write_obj(dir / "face.obj", meshes[i], "face.mtl", "skin");
      continue;
    }
    io::write_mesh(dir / (name + ext), meshes[i]);
  }
}

}  // namespace sculptor
