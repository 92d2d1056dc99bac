// Registration speed at the paper's resolution (template ~9.5k mandible, ~17.5k maxilla,
// ~10.7k face vertices; re-meshed scans of 60k vertices), split by stage, and, with --table,
// the accuracy table of docs/registration.md over many virtual-LUCY subjects x pre/post for
// the paper's method and the baselines (rigid ICP, NICP).
//
//   bench_registration --benchmark_format=json [--ours]   # speed (--ours: the refined stages)
//   bench_registration --table 20 [--first-seed 100] [--resolution coarse|full]
//       [--template mean|subject1] [--methods rigid,nicp,paper,ours] [--face-only] [--csv F]
//   prints (or appends to F) one CSV line per run:
//   part,method,seed,state,corr_mm,surface_mm,landmark_mm,flipped,degenerate,seconds
//   (scripts/registration_table.sh runs it and writes the table into docs/registration.md)
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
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

// ours = false: the paper's stages and weights exactly; true: the refined stages of
// docs/registration.md (denser node-spacing schedule for the bones; for the face coarse
// embedded-deformation stages first and rim-to-rim matches).
sr::RegistrationResult run_paper(const RegistrationCase& c, sa::Part part, bool ours, int threads = 0) {
  if (part == sa::Part::Face) {
    sr::LaplacianRegistrationOptions o = ours ? sr::LaplacianRegistrationOptions::refined() : sr::LaplacianRegistrationOptions{};
    o.threads = threads;
    if (ours) o.correspondences.match_boundaries = true;  // the LUCY scans end where the template does
    return sr::register_laplacian(c.template_mesh, c.target, c.landmarks, o);
  }
  auto o = part == sa::Part::Maxilla ? sr::EmbeddedDeformationOptions::maxilla()
                                     : sr::EmbeddedDeformationOptions::mandible();
  if (ours) o.node_spacing_mm = sr::EmbeddedDeformationOptions::refined_schedule();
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

bool g_ours = false;  // --ours: the refined stages

void BM_Register(benchmark::State& state, sa::Part part) {
  const auto c = sculptor::test::make_case(full_subject(1), full_subject(2), part, 60000, 0.02);
  for (auto _ : state) {
    const auto r = run_paper(c, part, g_ours);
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

// One line per run: part,method,subject,state,corr_mm,surface_mm,landmark_mm,flipped,degenerate,seconds
void print_run(std::FILE* out, const char* part, const char* method, int seed, int state,
               const RegistrationCase& c, const sr::RegistrationResult& r) {
  const double corr = sr::pointwise_distances(r.mesh.V, c.truth.V).mean();
  const double surface = sr::surface_distances(r.mesh.V, c.target).mean();
  Eigen::MatrixX3d a(c.landmark_vertices.size(), 3), b(c.landmark_vertices.size(), 3);
  for (Eigen::Index i = 0; i < c.landmark_vertices.size(); ++i) {
    a.row(i) = r.mesh.V.row(c.landmark_vertices(i));
    b.row(i) = c.truth.V.row(c.landmark_vertices(i));
  }
  const double landmark = sr::pointwise_distances(a, b).mean();
  const auto q = sculptor::triangle_quality(r.mesh.V, r.initial_alignment.apply(c.template_mesh.V),
                                            c.template_mesh.F);
  std::fprintf(out, "%s,%s,%d,%s,%.4f,%.4f,%.4f,%d,%d,%.3f\n", part, method, seed,
               state == 0 ? "pre" : "post", corr, surface, landmark, q.flipped, q.degenerate,
               r.seconds);
  std::fflush(out);
}

struct TableOptions {
  int subjects = 20, first_seed = 100;
  bool coarse = true, face_only = false, mean_template = true;
  std::string methods = "rigid,nicp,paper,ours";
  std::string csv;
};

int run_table(const TableOptions& t) {
  const sa::AnatomyOptions opts{t.coarse ? sa::AnatomyResolution::coarse() : sa::AnatomyResolution{}, 0};
  // The template: the mean subject (the generator's norm values; the paper registers its
  // model's mean template), or subject 1 as before.
  const sa::Subject templ = sa::generate_subject(t.mean_template ? sa::AnatomyParams{} : sa::sample_params(1), opts);
  const char* part_names[] = {"mandible", "maxilla", "face"};
  const sa::Part parts[] = {sa::Part::Mandible, sa::Part::Maxilla, sa::Part::Face};
  std::FILE* out = t.csv.empty() ? stdout : std::fopen(t.csv.c_str(), "a");
  if (!out) {
    std::fprintf(stderr, "bench_registration: cannot open %s\n", t.csv.c_str());
    return 1;
  }
  auto wants = [&](const char* m) { return ("," + t.methods + ",").find(std::string(",") + m + ",") != std::string::npos; };
  for (int k = 0; k < t.subjects; ++k) {
    const int seed = t.first_seed + k;
    const sa::Subject pre = sa::generate_subject(sa::sample_params(static_cast<std::uint64_t>(seed)), opts);
    const sa::Subject post = sa::apply_surgery(pre, sa::sample_plan(static_cast<std::uint64_t>(seed), sa::measure(pre)));
    for (int state = 0; state < 2; ++state) {
      const sa::Subject& target = state == 0 ? pre : post;
      for (int p = t.face_only ? 2 : 0; p < 3; ++p) {
        const int nv = static_cast<int>(sculptor::test::part_mesh(templ, parts[p]).V.rows());
        const auto c = sculptor::test::make_case(templ, target, parts[p], 2 * nv, 0.02, 0.0,
                                                 static_cast<std::uint64_t>(seed) * 2 + static_cast<std::uint64_t>(state));
        if (wants("rigid")) print_run(out, part_names[p], "rigid", seed, state, c, run_rigid(c));
        if (wants("nicp")) print_run(out, part_names[p], "nicp", seed, state, c, sr::register_nicp(c.template_mesh, c.target, c.landmarks));
        if (wants("paper")) print_run(out, part_names[p], "paper", seed, state, c, run_paper(c, parts[p], false));
        if (wants("ours")) print_run(out, part_names[p], "ours", seed, state, c, run_paper(c, parts[p], true));
      }
      std::fprintf(stderr, "table: subject %d (%d/%d) %s done\n", seed, k + 1, t.subjects, state == 0 ? "pre" : "post");
    }
  }
  if (out != stdout) std::fclose(out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  TableOptions t;
  bool table = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has = i + 1 < argc;
    if (a == "--table" && has) { table = true; t.subjects = std::atoi(argv[++i]); }
    else if (a == "--first-seed" && has) t.first_seed = std::atoi(argv[++i]);
    else if (a == "--resolution" && has) t.coarse = std::strcmp(argv[++i], "full") != 0;
    else if (a == "--methods" && has) t.methods = argv[++i];
    else if (a == "--csv" && has) t.csv = argv[++i];
    else if (a == "--template" && has) t.mean_template = std::strcmp(argv[++i], "mean") == 0;
    else if (a == "--face-only") t.face_only = true;
    else if (a == "--ours") g_ours = true;
  }
  if (table) return run_table(t);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
