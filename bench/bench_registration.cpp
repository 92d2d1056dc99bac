// Registration speed at the paper's resolution (template ~9.5k mandible, ~17.5k maxilla,
// ~10.7k face vertices; re-meshed scans of 60k vertices), split by stage, and, with --table,
// the accuracy table of docs/registration.md over many virtual-LUCY subjects x pre/post for
// the paper's method and the baselines (rigid ICP, NICP).
//
//   bench_registration --benchmark_format=json           # speed
//   bench_registration --table 20 --resolution coarse    # accuracy, 20 subjects x pre/post
//   (--face-only: the face rows only; --face-coarse-ed: ED stages before the face's Laplacian)
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "../tests/registration/lucy_fixture.hpp"
#include "sculptor/anatomy/surgery.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/registration/embedded_deformation.hpp"
#include "sculptor/registration/icp.hpp"
#include "sculptor/registration/laplacian_registration.hpp"
#include "sculptor/registration/metrics.hpp"
#include "sculptor/registration/nicp.hpp"

namespace {

namespace sa = sculptor::anatomy;
namespace sr = sculptor::registration;
using sculptor::TriMesh;
using sculptor::test::RegistrationCase;

bool g_face_coarse_ed = false;  // --face-coarse-ed

sr::RegistrationResult run_paper(const RegistrationCase& c, sa::Part part, int threads = 0) {
  if (part == sa::Part::Face) {
    sr::LaplacianRegistrationOptions o;
    o.threads = threads;
    if (g_face_coarse_ed) o.embedded_spacing_mm = {50.0, 20.0, 8.0};
    return sr::register_laplacian(c.template_mesh, c.target, c.landmarks, o);
  }
  auto o = part == sa::Part::Maxilla ? sr::EmbeddedDeformationOptions::maxilla()
                                     : sr::EmbeddedDeformationOptions::mandible();
  o.threads = threads;
  return sr::register_embedded_deformation(c.template_mesh, c.target, c.landmarks, o);
}

sr::RegistrationResult run_rigid(const RegistrationCase& c) {
  sr::RegistrationResult r;
  const auto t0 = std::chrono::steady_clock::now();
  r.mesh = c.template_mesh;
  r.initial_alignment = sr::procrustes(
      sr::evaluate_locations(c.template_mesh.V, c.template_mesh.F, c.landmarks.on_template),
      c.landmarks.on_target);
  r.mesh.V = sr::icp(c.template_mesh, c.target, {}, r.initial_alignment).transform.apply(c.template_mesh.V);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

const sa::Subject& full_subject(int seed) {
  static std::map<int, sa::Subject> cache;
  auto it = cache.find(seed);
  if (it == cache.end()) it = cache.emplace(seed, sa::generate_subject(sa::sample_params(static_cast<std::uint64_t>(seed)))).first;
  return it->second;
}

void BM_Register(benchmark::State& state, sa::Part part) {
  const auto c = sculptor::test::make_case(full_subject(1), full_subject(2), part, 60000, 0.02);
  for (auto _ : state) {
    const auto r = run_paper(c, part);
    benchmark::DoNotOptimize(r.mesh.V.data());
    for (size_t s = 0; s < r.stages.size(); ++s) {
      state.counters["stage" + std::to_string(s) + "_s"] = r.stages[s].seconds;
      state.counters["stage" + std::to_string(s) + "_solve_s"] = r.stages[s].solve_seconds;
    }
    state.counters["mean_corr_mm"] = sr::pointwise_distances(r.mesh.V, c.truth.V).mean();
    state.counters["mean_surface_mm"] = sr::surface_distances(r.mesh.V, c.target).mean();
  }
  state.counters["template_vertices"] = static_cast<double>(c.template_mesh.V.rows());
  state.counters["target_vertices"] = static_cast<double>(c.target.V.rows());
}
BENCHMARK_CAPTURE(BM_Register, mandible, sa::Part::Mandible)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Register, maxilla, sa::Part::Maxilla)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Register, face, sa::Part::Face)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

struct Row {
  double corr = 0, surface = 0, landmark = 0, seconds = 0;
  int flipped = 0, degenerate = 0, runs = 0;
  double worst_corr = 0;
};

void add(Row& row, const RegistrationCase& c, const sr::RegistrationResult& r) {
  const double corr = sr::pointwise_distances(r.mesh.V, c.truth.V).mean();
  row.corr += corr;
  row.worst_corr = std::max(row.worst_corr, corr);
  row.surface += sr::surface_distances(r.mesh.V, c.target).mean();
  Eigen::MatrixX3d a(c.landmark_vertices.size(), 3), b(c.landmark_vertices.size(), 3);
  for (Eigen::Index i = 0; i < c.landmark_vertices.size(); ++i) {
    a.row(i) = r.mesh.V.row(c.landmark_vertices(i));
    b.row(i) = c.truth.V.row(c.landmark_vertices(i));
  }
  row.landmark += sr::pointwise_distances(a, b).mean();
  const auto q = sculptor::triangle_quality(r.mesh.V, r.initial_alignment.apply(c.template_mesh.V),
                                            c.template_mesh.F);
  row.flipped += q.flipped;
  row.degenerate += q.degenerate;
  row.seconds += r.seconds;
  ++row.runs;
}

int run_table(int subjects, bool coarse, bool face_only) {
  const sa::AnatomyOptions opts{coarse ? sa::AnatomyResolution::coarse() : sa::AnatomyResolution{}, 0};
  const sa::Subject templ = sa::generate_subject(sa::sample_params(1), opts);
  const char* part_names[] = {"mandible", "maxilla", "face"};
  const sa::Part parts[] = {sa::Part::Mandible, sa::Part::Maxilla, sa::Part::Face};
  const char* methods[] = {"rigid ICP", "NICP (Amberg 2007)", "paper (ED / Laplacian)"};
  Row rows[3][3];
  for (int k = 0; k < subjects; ++k) {
    const auto seed = static_cast<std::uint64_t>(100 + k);
    const sa::Subject pre = sa::generate_subject(sa::sample_params(seed), opts);
    const auto cls = sa::skeletal_class_of_anb(sa::measure(pre).anb_deg);
    const sa::Subject post = sa::apply_surgery(pre, sa::sample_plan(seed, cls));
    for (int state = 0; state < 2; ++state) {
      const sa::Subject& target = state == 0 ? pre : post;
      for (int p = face_only ? 2 : 0; p < 3; ++p) {
        const int nv = static_cast<int>(sculptor::test::part_mesh(templ, parts[p]).V.rows());
        const auto c = sculptor::test::make_case(templ, target, parts[p], 2 * nv, 0.02, 0.0, seed * 2 + static_cast<std::uint64_t>(state));
        add(rows[p][0], c, run_rigid(c));
        add(rows[p][1], c, sr::register_nicp(c.template_mesh, c.target, c.landmarks));
        add(rows[p][2], c, run_paper(c, parts[p]));
      }
      std::fprintf(stderr, "table: subject %d/%d %s done\n", k + 1, subjects, state == 0 ? "pre" : "post");
    }
  }
  std::printf("| part | method | runs | corr. error mm (mean / worst) | surface dist. mm | landmark error mm | flipped | degenerate | time s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (int p = face_only ? 2 : 0; p < 3; ++p)
    for (int m = 0; m < 3; ++m) {
      const Row& r = rows[p][m];
      const double n = std::max(1, r.runs);
      std::printf("| %s | %s | %d | %.3f / %.3f | %.3f | %.3f | %d | %d | %.2f |\n", part_names[p],
                  methods[m], r.runs, r.corr / n, r.worst_corr, r.surface / n, r.landmark / n,
                  r.flipped, r.degenerate, r.seconds / n);
    }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--table") == 0 && i + 1 < argc) {
      bool coarse = true, face_only = false;
      for (int j = 1; j < argc; ++j) {
        if (std::strcmp(argv[j], "--resolution") == 0 && j + 1 < argc) coarse = std::strcmp(argv[j + 1], "full") != 0;
        if (std::strcmp(argv[j], "--face-only") == 0) face_only = true;
        if (std::strcmp(argv[j], "--face-coarse-ed") == 0) g_face_coarse_ed = true;
      }
      return run_table(std::atoi(argv[i + 1]), coarse, face_only);
    }
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
