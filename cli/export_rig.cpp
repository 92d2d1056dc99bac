#include <spdlog/spdlog.h>

#include <fstream>

#include "commands.hpp"
#include "model_arg.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/learning/appearance.hpp"
#include "sculptor/model/params_io.hpp"
#include "sculptor/model/rig_export.hpp"
#include "sculptor/render/image.hpp"

namespace sculptor::cli {
namespace {

// The appearance coefficients of an appearance.json (`sculptor generate --appearance-seed`).
Eigen::VectorXf read_appearance(const std::string& path) {
  std::ifstream in(path);
  SCULPTOR_CHECK(in.good(), IoError, "{}: cannot open", path);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: not JSON: {}", path, e.what()));
  }
  SCULPTOR_CHECK(j.is_object() && j.contains("appearance") && j["appearance"].is_array(),
                 FormatError, "{}: expected an object with an array 'appearance'", path);
  const auto a = j["appearance"].get<std::vector<float>>();
  return Eigen::Map<const Eigen::VectorXf>(a.data(), static_cast<Eigen::Index>(a.size()));
}

}  // namespace

Run add_export_rig(CLI::App& app) {
  auto* cmd = app.add_subcommand("export-rig", "Write a rigged, morphable glTF head (GLB)");
  cmd->footer(
      "One skinned mesh (mandible, maxilla, face) with joints root and jaw (the condyle "
      "midpoint),\n"
      "the model's skinning weights and morph targets Shape000..., Trait000..., Exp000...,\n"
      "Pose00..Pose22 (set Pose weights to R_jaw - I when turning the jaw). The file opens in the\n"
      "pose and shape of PARAMS.json (default: the mean head, jaw closed); the face is textured\n"
      "with the model's appearance (the mean, or --appearance A.json) unless --no-texture.\n"
      "See docs/gltf.md.\n\n"
      "Example:\n  sculptor export-rig --params head_000/params.json -o head.glb");
  struct Options {
    std::string model, params, appearance, out;
    int index = 0, shape = RigExportOptions{}.num_shape, trait = -1, expression = -1;
    bool no_pose = false, no_texture = false;
  };
  auto o = std::make_shared<Options>();
  cmd->add_option("--model", o->model, kModelHelp);
  cmd->add_option("--params", o->params, "Parameters JSON (one set, or a list with --index)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--index", o->index, "Which set of a parameter list")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--appearance", o->appearance, "appearance.json: texture coefficients")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--no-texture", o->no_texture, "Untextured face");
  cmd->add_option("--shape-targets", o->shape,
                  "Leading shape components as morph targets (-1 = all)")
      ->check(CLI::Range(-1, 100000));
  cmd->add_option("--trait-targets", o->trait, "Trait components as morph targets (-1 = all)")
      ->check(CLI::Range(-1, 100000));
  cmd->add_option("--expression-targets", o->expression, "Expressions as morph targets (-1 = all)")
      ->check(CLI::Range(-1, 100000));
  cmd->add_flag("--no-pose-targets", o->no_pose, "Leave out the 9 pose correctives");
  cmd->add_option("-o,--output", o->out, "Output .glb")->required();
  return [o] {
    const SculptorModel model = load_model_or_default(o->model);
    ModelParams params;
    if (!o->params.empty()) {
      const std::vector<ModelParams> all = read_params(o->params);
      SCULPTOR_CHECK(o->index < static_cast<int>(all.size()), InvalidArgument,
                     "{}: holds {} parameter set(s), --index {} is past the end", o->params,
                     all.size(), o->index);
      params = all[static_cast<std::size_t>(o->index)];
    }
    RigExportOptions ro;
    ro.num_shape = o->shape;
    ro.num_trait = o->trait;
    ro.num_expression = o->expression;
    ro.pose_correctives = !o->no_pose;
    SCULPTOR_CHECK(o->appearance.empty() || model.tex_mean.size() > 0, InvalidArgument,
                   "--appearance: the model '{}' has no appearance basis", model.name);
    if (!o->no_texture && model.tex_mean.size() > 0) {
      const Eigen::VectorXf alpha = o->appearance.empty()
                                        ? Eigen::VectorXf::Zero(model.num_appearance())
                                        : read_appearance(o->appearance);
      ro.face_texture_png =
          encode_png(learning::to_image(learning::appearance_texture(model, alpha)));
    }
    const std::filesystem::path out(o->out);
    write_rigged_glb(out, model, params, ro);
    spdlog::info("export-rig: {} ({} vertices, {} bytes) -> {}", model.name, model.num_vertices(),
                 std::filesystem::file_size(out), o->out);
    return 0;
  };
}

}  // namespace sculptor::cli
