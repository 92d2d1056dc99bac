// Synthetic CT of a full LUCY-sized volume (512 x 512 x ~250 at 0.48 x 0.48 x 1 mm) from the
// ArtiSynth mandible and maxilla (../shared/data, mm) inside a soft-tissue ellipsoid-like box;
// skipped when the data is absent. Target (synthetic-anatomy issue): one volume < 20 s.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "sculptor/anatomy/ct_synthesis.hpp"
#include "sculptor/core/primitives.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/render/image.hpp"

namespace {

using namespace sculptor;
using namespace sculptor::anatomy;

void BM_SynthesizeCt(benchmark::State& state) {
  const std::filesystem::path dir = "../shared/data/skull/artisynth/dynjaw";
  if (!std::filesystem::exists(dir / "jaw.obj")) {
    state.SkipWithError("../shared/data/skull/artisynth/dynjaw absent");
    return;
  }
  // ArtiSynth is +Z up: rotate to our +Y up (y <- z, z <- -y).
  auto load = [&](const char* name) {
    TriMesh m = io::read_mesh(dir / name);
    const Eigen::MatrixX3d V = m.V;
    m.V.col(1) = V.col(2);
    m.V.col(2) = -V.col(1);
    return m;
  };
  std::vector<CtStructure> s;
  s.push_back({load("maxilla.obj"), TissueLabel::Maxilla, TissueKind::Bone});
  s.push_back({load("jaw.obj"), TissueLabel::Mandible, TissueKind::Bone});
  Eigen::Vector3d lo =
      s[0].mesh.V.colwise().minCoeff().cwiseMin(s[1].mesh.V.colwise().minCoeff()).transpose();
  Eigen::Vector3d hi =
      s[0].mesh.V.colwise().maxCoeff().cwiseMax(s[1].mesh.V.colwise().maxCoeff()).transpose();
  s.push_back({box_mesh(lo - Eigen::Vector3d::Constant(12), hi + Eigen::Vector3d::Constant(12)),
               TissueLabel::SoftTissue, TissueKind::SoftTissue});
  CtSynthesisOptions o;
  o.threads = static_cast<int>(state.range(0));
  std::size_t voxels = 0;
  for (auto _ : state) {
    const SyntheticCt ct = synthesize_ct(s, o);
    voxels = ct.hu.num_voxels();
    benchmark::DoNotOptimize(ct.hu.voxels.data());
  }
  state.counters["Mvoxels"] = static_cast<double>(voxels) / 1e6;
  // SCULPTOR_BENCH_CT_PNG=FILE writes the mid-sagittal slice (window -200..1800 HU) to look at.
  if (const char* png = std::getenv("SCULPTOR_BENCH_CT_PNG")) {
    const SyntheticCt ct = synthesize_ct(s, o);
    const int i = ct.hu.dims.x() / 2, ny = ct.hu.dims.y(), nz = ct.hu.dims.z();
    Image img{ny, nz, std::vector<std::uint8_t>(static_cast<std::size_t>(4) * ny * nz, 255)};
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j) {
        const double v = std::clamp((ct.hu.at(i, j, k) + 200.0) / 2000.0, 0.0, 1.0);
        const std::size_t p = 4 * (static_cast<std::size_t>(nz - 1 - k) * ny + (ny - 1 - j));
        img.rgba[p] = img.rgba[p + 1] = img.rgba[p + 2] = static_cast<std::uint8_t>(255 * v);
      }
    write_png(png, img);
  }
}
BENCHMARK(BM_SynthesizeCt)
    ->ArgNames({"threads"})
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
