#include <spdlog/spdlog.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <random>

#include "commands.hpp"
#include "model_arg.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor::cli {

Run add_bench(CLI::App& app) {
  auto* cmd = app.add_subcommand("bench", "Time model evaluation");
  cmd->require_subcommand(1);
  cmd->footer("Example:\n  sculptor bench forward --model model.npz --batch 60 --threads 2");
  auto* fwd =
      cmd->add_subcommand("forward", "Median time of one batched evaluation (model loaded)");
  fwd->footer(
      "Last line: median_ms=<number>.\n\nExample:\n  sculptor bench forward --model model.npz "
      "--batch 16 --runs 50 --threads 2");
  struct Options {
    std::string model;
    int batch = 1, runs = 30, threads = 0;
  };
  auto o = std::make_shared<Options>();
  fwd->add_option("--model", o->model, "Model file")->required();
  fwd->add_option("--batch", o->batch, "Batch size")->check(CLI::PositiveNumber);
  fwd->add_option("--runs", o->runs, "Timed runs")->check(CLI::PositiveNumber);
  fwd->add_option("--threads", o->threads, "Threads (0 = all)")->check(CLI::NonNegativeNumber);
  auto* load =
      cmd->add_subcommand("load", "Time a model load and its peak memory against the array bytes");
  load->footer(
      "Run in a fresh process: peak RSS growth is measured from the process start.\n\n"
      "Example:\n  sculptor bench load --model model.npz");
  auto load_model_path = std::make_shared<std::string>();
  load->add_option("--model", *load_model_path, "Model file")->required()->check(CLI::ExistingFile);
  auto run_load = [load_model_path] {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    const long before_kib = usage.ru_maxrss;
    const auto t0 = std::chrono::steady_clock::now();
    const SculptorModel model = load_model(*load_model_path);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    getrusage(RUSAGE_SELF, &usage);
    const double growth_mb = static_cast<double>(usage.ru_maxrss - before_kib) * 1024.0 / 1e6;
    const double array_mb = static_cast<double>(model.array_bytes()) / 1e6;
    fmt::print("load_ms={:.1f}\narray_MB={:.2f}\npeak_growth_MB={:.2f}\npeak_ratio={:.3f}\n", ms,
               array_mb, growth_mb, growth_mb / array_mb);
    return 0;
  };
  return [o, load, run_load] {
    if (load->parsed()) return run_load();
    const auto t0 = std::chrono::steady_clock::now();
    const SculptorModel model = load_model(resolve_model_path(o->model));
    const double load_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::mt19937 rng(1);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    std::vector<ModelParams> params(static_cast<std::size_t>(o->batch));
    for (ModelParams& p : params) {
      p.shape = Eigen::VectorXf::NullaryExpr(model.num_shape(), [&] { return normal(rng); });
      p.trait = Eigen::VectorXf::NullaryExpr(model.num_trait(), [&] { return normal(rng); });
      p.global_rot = 0.1f * Eigen::Vector3f::NullaryExpr([&] { return normal(rng); });
      p.jaw_rot = 0.1f * Eigen::Vector3f::NullaryExpr([&] { return normal(rng); });
    }
    const ModelEvaluator evaluator(model);
    ForwardBatch out;
    evaluator.evaluate(params, out, {o->threads});  // warm-up: allocates the output
    std::vector<double> times;
    for (int r = 0; r < o->runs; ++r) {
      const auto a = std::chrono::steady_clock::now();
      evaluator.evaluate(params, out, {o->threads});
      times.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
    }
    std::sort(times.begin(), times.end());
    spdlog::info(
        "bench forward: {} vertices, batch {}, threads {}, {} runs; load {:.1f} ms; min {:.3f} ms",
        model.num_vertices(), o->batch, o->threads, o->runs, load_ms, times.front());
    fmt::print("median_ms={:.4f}\n", times[times.size() / 2]);
    return 0;
  };
}

}  // namespace sculptor::cli
