#include <spdlog/spdlog.h>

#include <chrono>

#include "commands.hpp"
#include "model_arg.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/io/npz.hpp"
#include "sculptor/model/mesh_export.hpp"
#include "sculptor/model/model_io.hpp"
#include "sculptor/model/params_io.hpp"
#include "sculptor/model/rig_export.hpp"

namespace sculptor::cli {

Run add_forward(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("forward", "Evaluate the model for one or a batch of parameter sets");
  cmd->footer(
      "PARAMS.json is one object or a list with optional keys shape, trait, expression (arrays;\n"
      "missing or short => zeros), global_rot, jaw_rot (axis-angle, rad), jaw_trans, transl (mm).\n"
      "OUT.npz holds vertices float32 [B,V,3] (model vertex order) and joints [B,2,3].\n"
      "With --meshes, one set of part meshes is written per parameter set (DIR/000/, DIR/001/...;\n"
      "a single set goes straight into DIR). GLB heads are rigged (docs/gltf.md); --static writes\n"
      "three static meshes instead.\n\n"
      "Example:\n  sculptor forward --model model.npz --params params.json -o out.npz --meshes out "
      "--format obj");
  struct Options {
    std::string model, params, out, meshes, format = "obj";
    int threads = 0;
    bool static_glb = false;
  };
  auto o = std::make_shared<Options>();
  cmd->add_option("--model", o->model, kModelHelp);
  cmd->add_option("--params", o->params, "Parameters JSON")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", o->out, "Output .npz")->required();
  cmd->add_option("--meshes", o->meshes, "Also write part meshes into this folder");
  cmd->add_option("--format", o->format, "Mesh format")
      ->check(CLI::IsMember({"obj", "ply", "stl", "glb"}));
  cmd->add_flag("--static", o->static_glb, "GLB: static part meshes, no rig");
  cmd->add_option("--threads", o->threads, "Threads (0 = all)")->check(CLI::NonNegativeNumber);
  return [o] {
    const auto t0 = std::chrono::steady_clock::now();
    const SculptorModel model = load_model_or_default(o->model);
    const std::vector<ModelParams> params = read_params(o->params);
    const auto t1 = std::chrono::steady_clock::now();
    ForwardBatch out;
    ModelEvaluator(model).evaluate(params, out, {o->threads});
    const auto t2 = std::chrono::steady_clock::now();
    const std::int64_t B = out.batch_size(), V = model.num_vertices();
    SCULPTOR_CHECK(out.vertices.allFinite(), NumericalError, "forward: non-finite vertices");
    io::NpzArchive npz;
    npz["vertices"] = io::NpyArray::from<float>(out.vertices.data(), {B, V, 3});
    npz["joints"] = io::NpyArray::from<float>(out.joints.data(), {B, kNumJoints, 3});
    io::write_npz(o->out, npz, /*compress=*/false);
    if (!o->meshes.empty()) {
      const io::MeshFormat format = io::mesh_format_from_name(o->format);
      for (std::int64_t b = 0; b < B; ++b) {
        const std::filesystem::path dir =
            B == 1 ? std::filesystem::path(o->meshes)
                   : std::filesystem::path(o->meshes) / fmt::format("{:03d}", b);
        if (format == io::MeshFormat::Glb && !o->static_glb) {
          write_rigged_glb(dir / "head.glb", model, params[static_cast<std::size_t>(b)]);
        } else {
          write_part_meshes(dir, model, out.vertices.row(b).data(), format);
        }
      }
    }
    using ms = std::chrono::duration<double, std::milli>;
    spdlog::info(
        "forward: {} parameter set(s), {} vertices; load {:.1f} ms, evaluate {:.2f} ms -> {}", B, V,
        ms(t1 - t0).count(), ms(t2 - t1).count(), o->out);
    return 0;
  };
}

}  // namespace sculptor::cli
