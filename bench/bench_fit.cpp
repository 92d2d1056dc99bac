// sculptor::fit (the front door, `sculptor fit`) on a real face without landmarks: the
// ICT-FaceKit neutral (../shared/data/ict-facekit, cm, its own frame) against the built-in
// model, units check and placement search included, as one call. Issue #15's goal: <= 1 s,
// converged. Skipped where the shared data is absent.
//
//   build/release/bin/bench_fit --benchmark_format=json
#include <benchmark/benchmark.h>

#include <filesystem>

#include "sculptor/io/mesh_io.hpp"
#include "sculptor/sculptor.hpp"

namespace {

const std::filesystem::path kIct = "../shared/data/ict-facekit/generic_neutral_mesh.obj";

// The built-in model and the ICT face as a scan; false (the benchmark skipped) where it is absent.
bool setup(benchmark::State& state, const sculptor::SculptorModel*& model, sculptor::Scan& scan) {
  if (!std::filesystem::exists(kIct)) {
    state.SkipWithError("../shared/data/ict-facekit absent (run from the repository root)");
    return false;
  }
  static const sculptor::SculptorModel m = sculptor::load();
  model = &m;
  scan.source = kIct.string();
  scan.parts.emplace_back("face", sculptor::io::read_mesh(kIct));
  return true;
}

void BM_FitRealFaceWithoutLandmarks(benchmark::State& state) {
  const sculptor::SculptorModel* model = nullptr;
  sculptor::Scan scan;
  if (!setup(state, model, scan)) return;
  for (auto _ : state) {
    const sculptor::HeadFit f = sculptor::fit(*model, scan);
    benchmark::DoNotOptimize(f.vertices.data());
    state.counters["converged"] = f.converged ? 1.0 : 0.0;
    state.counters["rounds"] = f.report["rounds"].get<double>();
    state.counters["placement_s"] = f.report["placement_seconds"].get<double>();
    state.counters["fit_s"] = f.report["fit_seconds"].get<double>();
    state.counters["face_rms_mm"] = f.report["parts"]["face"]["model_to_scan_rms_mm"].get<double>();
  }
}
BENCHMARK(BM_FitRealFaceWithoutLandmarks)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

// The baseline: what `sculptor fit` did before the placement search (the scan as given, in its
// units, the library's 1e-4 mm tolerance), side by side.
void BM_FitRealFaceAsGivenBaseline(benchmark::State& state) {
  const sculptor::SculptorModel* model = nullptr;
  sculptor::Scan scan;
  if (!setup(state, model, scan)) return;
  sculptor::HeadFitOptions o;
  o.place = false;
  o.closest_point = {};
  for (auto _ : state) {
    try {
      const sculptor::HeadFit f = sculptor::fit(*model, scan, o);
      state.counters["converged"] = f.converged ? 1.0 : 0.0;
      state.counters["face_rms_mm"] = f.report["parts"]["face"]["model_to_scan_rms_mm"].get<double>();
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());  // the scan is not near the model frame
      return;
    }
  }
}
BENCHMARK(BM_FitRealFaceAsGivenBaseline)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
