// The paper's applications (sculptor/applications.hpp) on the built-in model, one subject each,
// fits included: the goal is <= 2 s per application. The subject is a held-out
// virtual-LUCY head in the model's topology (vertex fits); the *_ClosestPoint cases use Badin's
// real meshes (any topology: placement + closest-point fit; skipped without ../shared/data).
//   ./build/release/bin/bench_applications --benchmark_format=json --benchmark_out=out/bench_applications.json
#include <benchmark/benchmark.h>

#include <filesystem>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/applications.hpp"
#include "sculptor/io/mesh_io.hpp"

namespace {
using namespace sculptor;
namespace fs = std::filesystem;

const SculptorModel& model() {
  static const SculptorModel m = load();
  return m;
}

const anatomy::Subject& subject() {
  static const anatomy::Subject s = anatomy::generate_subject(anatomy::sample_params(9001));
  return s;
}

Scan scan(const std::vector<std::string>& parts) {
  Scan out;
  out.source = "virtual-LUCY subject";
  for (const std::string& p : parts)
    out.parts.emplace_back(p, p == "mandible" ? subject().mandible : p == "maxilla" ? subject().maxilla : subject().face);
  return out;
}

const fs::path kBadin = "../shared/data/skull/artisynth/badin";

void BM_Generate(benchmark::State& state) {
  GeneratorOptions g;
  g.trait_sd = 1;
  g.jaw_open_max_deg = 20;
  for (auto _ : state) {
    const std::vector<ModelParams> p = generate_params(model(), g, 1, 1);
    benchmark::DoNotOptimize(meshes(model(), p[0]));
  }
}
BENCHMARK(BM_Generate)->Unit(benchmark::kMillisecond);

void BM_Complete(benchmark::State& state) {
  CompletionOptions o;
  o.variants = static_cast<int>(state.range(0));
  const Scan s = scan({"maxilla"});
  for (auto _ : state) benchmark::DoNotOptimize(complete_head(model(), s, o));
}
BENCHMARK(BM_Complete)->Arg(0)->Arg(3)->Unit(benchmark::kMillisecond);

void BM_Complete_ClosestPoint(benchmark::State& state) {
  if (!fs::exists(kBadin / "badinmaxilla.obj")) {
    state.SkipWithError("needs ../shared/data/skull/artisynth/badin");
    return;
  }
  Scan s;
  s.source = "Badin's maxilla";
  s.parts.emplace_back("maxilla", io::read_mesh(kBadin / "badinmaxilla.obj"));
  for (auto _ : state) benchmark::DoNotOptimize(complete_head(model(), s));
}
BENCHMARK(BM_Complete_ClosestPoint)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_Fuse(benchmark::State& state) {
  const Eigen::VectorXd a = head_in_model_topology(model(), scan({"mandible", "maxilla", "face"}));
  for (auto _ : state) benchmark::DoNotOptimize(fuse_heads(model(), a, a));
}
BENCHMARK(BM_Fuse)->Unit(benchmark::kMillisecond);

void BM_Edit(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(edit_face(model(), subject().face, {{0, 2.0f}}));
}
BENCHMARK(BM_Edit)->Unit(benchmark::kMillisecond);

void BM_Edit_ClosestPoint(benchmark::State& state) {
  if (!fs::exists(kBadin / "badinface.obj")) {
    state.SkipWithError("needs ../shared/data/skull/artisynth/badin");
    return;
  }
  const TriMesh face = io::read_mesh(kBadin / "badinface.obj");
  for (auto _ : state) benchmark::DoNotOptimize(edit_face(model(), face, {{0, 2.0f}}));
}
BENCHMARK(BM_Edit_ClosestPoint)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_PredictSurgery(benchmark::State& state) {
  anatomy::SurgeryPlan plan;
  plan.bsso_mm = 5;
  const Scan s = scan({"mandible", "maxilla", "face"});
  for (auto _ : state) benchmark::DoNotOptimize(predict_surgery(model(), s, plan));
}
BENCHMARK(BM_PredictSurgery)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
