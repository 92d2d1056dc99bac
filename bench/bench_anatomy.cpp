// Procedural subject generation at the default resolution (~9.5k / 17.5k / 10.7k vertices) and
// one surgery; the synthetic-anatomy issue asks for 72 subjects with meshes in under 60 s.
// (Speed is measured here, not asserted in unit tests.)
#include <benchmark/benchmark.h>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/surgery.hpp"

namespace {

using namespace sculptor::anatomy;

void BM_GenerateSubject(benchmark::State& state) {
  generate_subject({});  // landmark-id template is built once per resolution
  std::uint64_t seed = 0;
  for (auto _ : state) {
    const Subject s = generate_subject(sample_params(++seed));
    benchmark::DoNotOptimize(s.face.V.data());
  }
}
BENCHMARK(BM_GenerateSubject)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ApplySurgery(benchmark::State& state) {
  const Subject pre = generate_subject(sample_params(3, SkeletalClass::II));
  const SurgeryPlan plan = sample_plan(3, measure(pre));
  for (auto _ : state) {
    const Subject post = apply_surgery(pre, plan);
    benchmark::DoNotOptimize(post.face.V.data());
  }
}
BENCHMARK(BM_ApplySurgery)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
