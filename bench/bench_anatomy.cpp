// Procedural subject generation at the default resolution (~9.5k / 17.5k / 10.7k vertices) and
// one surgery; the synthetic-anatomy issue asks for 72 subjects with meshes in under 60 s.
// (Speed is measured here, not asserted in unit tests.) BM_GenerateSubjectReal: the same on the
// real-anatomy templates (docs/templates.md; skipped without ../shared/data).
#include <benchmark/benchmark.h>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/surgery.hpp"
#include "sculptor/anatomy/templates.hpp"
#include "sculptor/templates/real_templates.hpp"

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

void BM_GenerateSubjectReal(benchmark::State& state) {
  const auto root = sculptor::templates::find_data_root();
  if (root.empty()) {
    state.SkipWithError("../shared/data not found: no real templates");
    return;
  }
  AnatomyOptions o;
  o.templates = sculptor::templates::load_or_build_real_templates(root);
  generate_subject({}, o);  // the per-template caches (held centres, anchors, identity projector)
  std::uint64_t seed = 0;
  for (auto _ : state) {
    const Subject s = generate_subject(sample_params(++seed), o);
    benchmark::DoNotOptimize(s.face.V.data());
  }
}
BENCHMARK(BM_GenerateSubjectReal)->Unit(benchmark::kMillisecond)->UseRealTime();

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
