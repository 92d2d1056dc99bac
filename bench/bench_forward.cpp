// Forward evaluation at the official model size (27051 skull + 10710 face vertices, 50 shape +
// 10 trait components, float32), batch 1/16/60, threads 1/2, next to a memory-bandwidth probe
// that streams as many bytes as the bases. bench/compare.sh runs this beside the PyTorch
// version of the official layer and prints the ratios.
//
// The model is SCULPTOR_BENCH_MODEL (a .npz or paradict.npy) when set, else make_random_model().
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>

#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/model_io.hpp"
#include "sculptor/model/random_model.hpp"

namespace {

using namespace sculptor;

const SculptorModel& bench_model() {
  static const std::unique_ptr<SculptorModel> model = [] {
    const char* path = std::getenv("SCULPTOR_BENCH_MODEL");
    return std::make_unique<SculptorModel>(path ? load_model(path) : make_random_model());
  }();
  return *model;
}

std::vector<ModelParams> random_params(const SculptorModel& m, int batch) {
  std::mt19937 rng(1);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<ModelParams> params(static_cast<std::size_t>(batch));
  for (ModelParams& p : params) {
    p.shape = Eigen::VectorXf::NullaryExpr(m.num_shape(), [&] { return normal(rng); });
    p.trait = Eigen::VectorXf::NullaryExpr(m.num_trait(), [&] { return normal(rng); });
    p.global_rot = 0.1f * Eigen::Vector3f::NullaryExpr([&] { return normal(rng); });
    p.jaw_rot = 0.1f * Eigen::Vector3f::NullaryExpr([&] { return normal(rng); });
  }
  return params;
}

// Bytes one evaluation must read at least once: the template and every basis.
std::size_t basis_bytes(const SculptorModel& m) {
  return sizeof(float) * (m.v_template.size() + m.shapedirs.size() + m.traitdirs.size() +
                          m.posedirs.size() + m.exprdirs.size() + m.lbs_weights.size());
}

void BM_Forward(benchmark::State& state) {
  const SculptorModel& m = bench_model();
  const int batch = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const ModelEvaluator evaluator(m);
  const std::vector<ModelParams> params = random_params(m, batch);
  ForwardBatch out;
  evaluator.evaluate(params, out, {threads});
  for (auto _ : state) {
    evaluator.evaluate(params, out, {threads});
    benchmark::DoNotOptimize(out.vertices.data());
    benchmark::ClobberMemory();
  }
  state.counters["vertices"] = m.num_vertices();
  state.counters["basis_MB"] = static_cast<double>(basis_bytes(m)) / 1e6;
}
BENCHMARK(BM_Forward)
    ->ArgNames({"batch", "threads"})
    ->ArgsProduct({{1, 16, 60}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Reads as many bytes as the bases once (a sum, so nothing can be skipped): the floor for a
// batch-1 evaluation, which must touch every basis value.
void BM_StreamBasisBytes(benchmark::State& state) {
  const SculptorModel& m = bench_model();
  const int threads = static_cast<int>(state.range(0));
  const std::size_t n = basis_bytes(m) / sizeof(float);
  std::vector<float> data(n, 1.0f);
  for (auto _ : state) {
    float total = 0.0f;
    // Eigen's vectorised sum keeps several partial sums, so each chunk is bound by memory and
    // not by the latency of one floating-point add chain.
#pragma omp parallel num_threads(threads) reduction(+ : total)
    {
      const std::size_t t = static_cast<std::size_t>(omp_get_thread_num());
      const std::size_t nt = static_cast<std::size_t>(omp_get_num_threads());
      const std::size_t begin = n * t / nt, end = n * (t + 1) / nt;
      total += Eigen::Map<const Eigen::VectorXf>(data.data() + begin,
                                                 static_cast<Eigen::Index>(end - begin))
                   .sum();
    }
    benchmark::DoNotOptimize(total);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * n * sizeof(float)));
}
BENCHMARK(BM_StreamBasisBytes)
    ->ArgNames({"threads"})
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Load time of the full-size model from our .npz (peak memory of a load is measured in a fresh
// process by `sculptor bench load`, where the high-water mark is not raised by this setup).
void BM_LoadModel(benchmark::State& state) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / "sculptor_bench_model.npz";
  save_model(path, bench_model());
  for (auto _ : state) {
    SculptorModel loaded = load_model(path);
    benchmark::DoNotOptimize(loaded.shapedirs.data());
  }
  state.counters["file_MB"] = static_cast<double>(std::filesystem::file_size(path)) / 1e6;
  std::filesystem::remove(path);
}
BENCHMARK(BM_LoadModel)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace

BENCHMARK_MAIN();
