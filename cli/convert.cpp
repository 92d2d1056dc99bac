#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "sculptor/io/mesh_io.hpp"

namespace sculptor::cli {

Run add_convert(CLI::App& app) {
  auto* cmd = app.add_subcommand("convert", "Convert a mesh between OBJ, PLY, STL (and write GLB)");
  cmd->footer("The formats follow the extensions.\n\nExample:\n  sculptor convert jaw.obj jaw.ply");
  auto in = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  cmd->add_option("input", *in, "Input mesh (.obj, .ply, .stl)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("output", *out, "Output mesh (.obj, .ply, .stl, .glb)")->required();
  return [=] {
    const TriMesh mesh = io::read_mesh(*in);
    io::write_mesh(*out, mesh);
    spdlog::info("convert: {} vertices, {} triangles -> {}", mesh.num_vertices(), mesh.num_faces(),
                 *out);
    return 0;
  };
}

}  // namespace sculptor::cli
