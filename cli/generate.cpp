#include <spdlog/spdlog.h>

#include <optional>
#include <random>

#include "commands.hpp"
#include "disk_space.hpp"
#include "model_arg.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/progress.hpp"
#include "sculptor/io/landmarks_io.hpp"
#include "sculptor/learning/appearance.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/mesh_export.hpp"
#include "sculptor/model/params_io.hpp"
#include "sculptor/render/image.hpp"

namespace sculptor::cli {
namespace {

// "0=1.5,3=-2" -> trait coefficients (component index = value).
Eigen::VectorXf parse_trait(const std::string& spec, int n) {
  Eigen::VectorXf g = Eigen::VectorXf::Zero(n);
  std::size_t at = 0;
  while (at < spec.size()) {
    const std::size_t comma = std::min(spec.find(',', at), spec.size());
    const std::string item = spec.substr(at, comma - at);
    int k = -1;
    double value = 0;
    char tail = 0;
    SCULPTOR_CHECK(std::sscanf(item.c_str(), "%d=%lf%c", &k, &value, &tail) == 2, InvalidArgument,
                   "--trait '{}': expected INDEX=VALUE pairs separated by commas, e.g. 0=1.5,2=-1",
                   spec);
    SCULPTOR_CHECK(k >= 0 && k < n, InvalidArgument, "--trait '{}': component {} outside 0..{}",
                   spec, k, n - 1);
    g(k) = static_cast<float>(value);
    at = comma + 1;
  }
  return g;
}

}  // namespace

Run add_generate(CLI::App& app) {
  auto* cmd = app.add_subcommand("generate", "Random or specified skeleton-consistent heads");
  cmd->footer(
      "Each head gets DIR/head_NNN/ with mandible, maxilla and face meshes (or head.glb),\n"
      "params.json (the coefficients, for `sculptor forward`) and landmarks.mrk.json.\n"
      "Shape coefficients are drawn from N(0, shape-sd^2); --trait sets trait components\n"
      "(0-based index=value); --jaw-open rotates the jaw about the condyle axis.\n"
      "--appearance-seed draws appearance coefficients alpha ~ N(0, appearance-sd^2) and writes\n"
      "the face textured with A(alpha) = mean + basis alpha (clamped to [0, 1]): face.obj +\n"
      "face.mtl + face_albedo.png (OBJ, the default then), or the PNG embedded in head.glb;\n"
      "alpha goes to appearance.json.\n\n"
      "Examples:\n  sculptor generate --seed 1 --count 4 --trait 0=2 --jaw-open 10 -o out/heads\n"
      "  sculptor generate --seed 2 --appearance-seed 7 --format glb -o out/textured");
  struct Options {
    std::string model, out, trait, format = "ply";
    std::uint64_t seed = 0;
    int count = 1;
    double shape_sd = 1.0, jaw_open_deg = 0.0, appearance_sd = 1.0;
    std::optional<std::uint64_t> appearance_seed;
  };
  auto o = std::make_shared<Options>();
  cmd->add_option("--model", o->model, kModelHelp);
  cmd->add_option("-o,--output", o->out, "Output folder")->required();
  cmd->add_option("--seed", o->seed, "Random seed");
  cmd->add_option("--count", o->count, "Number of heads")->check(CLI::PositiveNumber);
  cmd->add_option("--shape-sd", o->shape_sd, "Standard deviation of the shape coefficients")
      ->check(CLI::Range(0.0, 5.0));
  cmd->add_option("--trait", o->trait, "Trait coefficients, e.g. 0=1.5,2=-1");
  cmd->add_option("--jaw-open", o->jaw_open_deg, "Jaw opening, degrees")
      ->check(CLI::Range(-5.0, 40.0));
  auto* format_opt = cmd->add_option("--format", o->format, "Mesh format (obj with --appearance-seed)")
      ->check(CLI::IsMember({"obj", "ply", "stl", "glb"}));
  cmd->add_option("--appearance-seed", o->appearance_seed,
                  "Seed of the appearance coefficients: writes a textured face");
  cmd->add_option("--appearance-sd", o->appearance_sd,
                  "Standard deviation of the appearance coefficients")
      ->check(CLI::Range(0.0, 5.0));
  return [o, format_opt] {
    const SculptorModel model = load_model_or_default(o->model);
    std::mt19937_64 rng(o->seed);
    std::normal_distribution<float> normal(0.0f, static_cast<float>(o->shape_sd));
    const Eigen::VectorXf trait =
        o->trait.empty() ? Eigen::VectorXf() : parse_trait(o->trait, model.num_trait());
    if (o->appearance_seed && format_opt->count() == 0) o->format = "obj";
    SCULPTOR_CHECK(!o->appearance_seed || o->format == "obj" || o->format == "glb",
                   InvalidArgument,
                   "--appearance-seed: a textured face needs --format obj or glb, not {}", o->format);
    SCULPTOR_CHECK(!o->appearance_seed || model.num_appearance() > 0 || model.tex_mean.size() > 0,
                   InvalidArgument,
                   "--appearance-seed: the model '{}' has no appearance basis (tex_mean); learn one "
                   "with `sculptor learn` or use the built-in default model",
                   model.name);
    std::mt19937_64 appearance_rng(o->appearance_seed.value_or(0));
    std::normal_distribution<float> appearance_normal(0.0f, static_cast<float>(o->appearance_sd));
    const io::MeshFormat format = io::mesh_format_from_name(o->format);
    const ModelEvaluator evaluator(model);
    auto draw_params = [&] {
      ModelParams p;
      p.shape = Eigen::VectorXf::NullaryExpr(model.num_shape(),
                                             [&] { return o->shape_sd > 0 ? normal(rng) : 0.0f; });
      p.trait = trait;
      // Opening turns the chin down: a positive rotation about +X (the condyle axis).
      p.jaw_rot =
          Eigen::Vector3f(static_cast<float>(o->jaw_open_deg * 3.14159265358979 / 180.0), 0, 0);
      return p;
    };
    auto write_head = [&](const std::filesystem::path& dir, const ModelParams& params, const float* vertices,
                          std::mt19937_64& arng) {
      std::string texture_png;
      nlohmann::json appearance;
      if (o->appearance_seed) {
        const Eigen::VectorXf alpha = Eigen::VectorXf::NullaryExpr(model.num_appearance(), [&] {
          return o->appearance_sd > 0 ? appearance_normal(arng) : 0.0f;
        });
        texture_png = encode_png(learning::to_image(learning::appearance_texture(model, alpha)));
        appearance = {{"appearance", std::vector<float>(alpha.data(), alpha.data() + alpha.size())},
                      {"appearance_seed", *o->appearance_seed},
                      {"appearance_sd", o->appearance_sd}};
      }
      write_part_meshes(dir, model, vertices, format, texture_png);
      write_bytes_atomic(dir / "params.json", params_to_json(params).dump(2));
      // Beside params.json (which `sculptor forward` reads and which holds geometry only).
      if (!appearance.is_null()) write_bytes_atomic(dir / "appearance.json", appearance.dump(2));
      io::LandmarkSet lm;
      const Eigen::Map<const VerticesF> V(vertices, model.num_vertices(), 3);
      for (const LandmarkGroup& g : model.landmarks) {
        if (g.name != "skeletal" && g.name != "facial") continue;
        for (Eigen::Index i = 0; i < g.vertices.rows(); ++i) {
          Eigen::RowVector3d p = Eigen::RowVector3d::Zero();
          for (int c = 0; c < 3; ++c) p += g.weights(i, c) * V.row(g.vertices(i, c)).cast<double>();
          lm.names.push_back(g.names[static_cast<std::size_t>(i)]);
          lm.points.conservativeResize(lm.points.rows() + 1, 3);
          lm.points.bottomRows(1) = p;
        }
      }
      if (!lm.names.empty()) io::write_landmarks(dir / "landmarks.mrk.json", lm);
    };
    // Heads are drawn, evaluated and written in chunks (memory stays bounded for any --count; the
    // random streams are the same as one batch's). The first chunk's first head is also written
    // once to a probe folder to measure a head, so that a request the disk cannot hold is refused
    // before anything is written.
    constexpr int kChunk = 64;
    std::vector<ModelParams> params;
    ForwardBatch out;
    std::filesystem::create_directories(o->out);
    ProgressTask progress("generate", o->count);
    for (int first = 0; first < o->count; first += kChunk) {
      const int n = std::min(kChunk, o->count - first);
      params.clear();
      for (int i = 0; i < n; ++i) params.push_back(draw_params());
      evaluator.evaluate(params, out);
      if (first == 0) {
        const std::filesystem::path probe = std::filesystem::path(o->out) / ".size_probe";
        std::mt19937_64 arng = appearance_rng;  // the real stream is not advanced
        write_head(probe, params[0], out.vertices.row(0).data(), arng);
        const std::uint64_t head_bytes = folder_bytes(probe);
        std::filesystem::remove_all(probe);
        check_output_fits("generate", o->out, head_bytes, o->count, "head");
      }
      for (int i = 0; i < n; ++i) {
        const int b = first + i;
        write_head(std::filesystem::path(o->out) / fmt::format("head_{:03d}", b), params[static_cast<std::size_t>(i)],
                   out.vertices.row(i).data(), appearance_rng);
        progress.advance();
      }
    }
    spdlog::info("generate: {} head(s) from {} -> {}", o->count, model.name, o->out);
    return 0;
  };
}

}  // namespace sculptor::cli
