// Registration speed at the paper's resolution (template ~9.5k mandible, ~17.5k maxilla,
// ~10.7k face vertices; re-meshed scans of 60k vertices), split by stage, and, with --table,
// the accuracy table of docs/registration.md over many virtual-LUCY subjects x pre/post for
// the paper's method, the shape-prior pipeline and the baselines (rigid ICP, NICP).
//
//   bench_registration --benchmark_format=json [--ours]   # speed (--ours: the refined stages;
//       BM_RegisterPrior: the shape-prior pipeline, prior from seeds 1000..1029)
//   bench_registration --table 20 [--first-seed 100] [--resolution coarse|full]
//       [--template mean|subject1] [--face-only] [--parts mandible,maxilla,face] [--csv F]
//       [--methods rigid,nicp,paper,ours,prior,prioronly,priorpaper,truth]
//         (prior = fit + short stages, prioronly = the fit alone, priorpaper = fit + the
//          paper's stages, truth = the ground truth's own flips against the template)
//       [--prior-subjects 100] [--prior-first-seed 1000] [--prior-components 80]
//       [--prior-lambda 1e-3] [--prior-bone-sigma 5,2 (default: 5,2 mandible / 5 maxilla)]
//       [--prior-face-ed 20,8|none] [--prior-guard original|fit] [--prior-fit-repair 0|1]
//       [--face-iterations N] [--face-ed-iterations N]   (experiments, docs/registration.md)
//   prints (or appends to F) one CSV line per run:
//   part,method,seed,state,corr_mm,surface_mm,landmark_mm,flipped,degenerate,seconds
//   (scripts/registration_table.sh runs it and writes the table into docs/registration.md)
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <map>
#include <string>
#include <vector>

#include "../tests/registration/lucy_fixture.hpp"
#include "sculptor/anatomy/surgery.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/registration/embedded_deformation.hpp"
#include "sculptor/registration/icp.hpp"
#include "sculptor/registration/laplacian_registration.hpp"
#include "sculptor/registration/recipe.hpp"
#include "sculptor/registration/nicp.hpp"
#include "sculptor/registration/shape_prior.hpp"

namespace {

namespace sa = sculptor::anatomy;
namespace sr = sculptor::registration;
using sculptor::TriMesh;
using sculptor::test::RegistrationCase;

bool g_separable = true;  // --no-separable: the previous solver (stale full factor as preconditioner)
int g_face_iterations = 0;  // --face-iterations N: Laplacian updates per stage (0: the default)
int g_face_ed_iterations = 0;  // --face-ed-iterations N: the face's ED updates per stage

// ours = false: the paper's stages and weights exactly; true: the refined stages of
// docs/registration.md (denser node-spacing schedule for the bones; for the face coarse
// embedded-deformation stages first and rim-to-rim matches).
// fold_reference: the original template when c.template_mesh is a shape-prior fit.
sr::RegistrationResult run_paper(const RegistrationCase& c, sa::Part part, bool ours, int threads = 0,
                                 const Eigen::MatrixX3d& fold_reference = {}) {
  if (part == sa::Part::Face) {
    sr::LaplacianRegistrationOptions o = ours ? sr::LaplacianRegistrationOptions::refined() : sr::LaplacianRegistrationOptions{};
    o.threads = threads;
    o.fold_reference = fold_reference;
    o.separable_preconditioner = g_separable;
    if (g_face_iterations > 0) o.iterations_per_stage = g_face_iterations;
      if (g_face_ed_iterations > 0) o.embedded_iterations = g_face_ed_iterations;
    if (ours) o.correspondences.match_boundaries = true;  // the LUCY scans end where the template does
    return sr::register_laplacian(c.template_mesh, c.target, c.landmarks, o);
  }
  auto o = part == sa::Part::Maxilla ? sr::EmbeddedDeformationOptions::maxilla()
                                     : sr::EmbeddedDeformationOptions::mandible();
  if (ours) o.node_spacing_mm = sr::EmbeddedDeformationOptions::refined_schedule();
  o.threads = threads;
  o.fold_reference = fold_reference;
  o.separable_preconditioner = g_separable;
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

// CPU seconds of the whole process (all threads): the wall time on the shared 2 cores depends
// on what else runs there.
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void BM_Register(benchmark::State& state, sa::Part part) {
  const auto c = sculptor::test::make_case(full_subject(1), full_subject(2), part, 60000, 0.02);
  for (auto _ : state) {
    const double cpu0 = process_cpu_seconds();
    const auto r = run_paper(c, part, g_ours);
    state.counters["process_cpu_s"] = process_cpu_seconds() - cpu0;  // all threads
    state.counters["total_s"] = r.seconds;
    benchmark::DoNotOptimize(r.mesh.V.data());
    for (size_t s = 0; s < r.stages.size(); ++s) {
      state.counters["stage" + std::to_string(s) + "_s"] = r.stages[s].seconds;
      state.counters["stage" + std::to_string(s) + "_solve_s"] = r.stages[s].solve_seconds;
    }
    state.counters["mean_corr_mm"] = sculptor::pointwise_distances(r.mesh.V, c.truth.V).mean();
    state.counters["mean_surface_mm"] = sculptor::surface_distances(r.mesh.V, c.target).mean();
  }
  state.counters["template_vertices"] = static_cast<double>(c.template_mesh.V.rows());
  state.counters["target_vertices"] = static_cast<double>(c.target.V.rows());
}
// The same pair through the library's recipe (registration/recipe.hpp, what `sculptor register`
// runs): the scan's unit check and defect inspection/repair first, then the same stages (refined
// with --ours, else the paper's). Side by side with BM_Register: the cost of the robustness.
void BM_RegisterRecipe(benchmark::State& state, sa::Part part) {
  const auto c = sculptor::test::make_case(full_subject(1), full_subject(2), part, 60000, 0.02);
  sr::PartRegistrationOptions o;
  o.part = part == sa::Part::Mandible ? "mandible" : part == sa::Part::Maxilla ? "maxilla" : "face";
  o.stages = g_ours ? "refined" : "paper";
  o.match_rims = g_ours && part == sa::Part::Face;
  for (auto _ : state) {
    const double cpu0 = process_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    const sr::PartRegistration r = sr::register_part(c.template_mesh, c.target, c.landmarks, o);
    state.counters["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.counters["process_cpu_s"] = process_cpu_seconds() - cpu0;
    state.counters["total_s"] = r.result.seconds;
    state.counters["repaired"] = r.scan_repair.changed() ? 1.0 : 0.0;
    state.counters["mean_corr_mm"] = sculptor::pointwise_distances(r.result.mesh.V, c.truth.V).mean();
    state.counters["mean_surface_mm"] = r.distance_mm.mean();
  }
}
BENCHMARK_CAPTURE(BM_RegisterRecipe, mandible, sa::Part::Mandible)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_RegisterRecipe, maxilla, sa::Part::Maxilla)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_RegisterRecipe, face, sa::Part::Face)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

// The shape-prior pipeline at full resolution: PCA of 30 training subjects x pre/post (seeds
// 1000..1029, not the timed pair 1 -> 2), the fit, then the stages after it
// (bone_schedule_after_prior; for the face the refined stages).
const sr::ShapePrior& full_prior(sa::Part part) {
  static std::map<int, sr::ShapePrior> cache;
  auto it = cache.find(static_cast<int>(part));
  if (it != cache.end()) return it->second;
  std::vector<Eigen::MatrixX3d> shapes;
  for (int k = 0; k < 30; ++k) {
    const sa::Subject& pre = full_subject(1000 + k);
    const sa::Subject post = sa::apply_surgery(pre, sa::sample_plan(static_cast<std::uint64_t>(1000 + k), sa::measure(pre)));
    shapes.push_back(sculptor::test::part_mesh(pre, part).V);
    shapes.push_back(sculptor::test::part_mesh(post, part).V);
  }
  return cache.emplace(static_cast<int>(part), sr::build_shape_prior(shapes, 80)).first->second;
}

void BM_RegisterPrior(benchmark::State& state, sa::Part part) {
  const auto c = sculptor::test::make_case(full_subject(1), full_subject(2), part, 60000, 0.02);
  const sr::ShapePrior& prior = full_prior(part);
  for (auto _ : state) {
    sr::ShapePriorFitOptions fo;
    fo.repair_folds = false;
    if (part == sa::Part::Face) fo.correspondences.match_boundaries = true;
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = process_cpu_seconds();
    const sr::ShapePriorFit fit = sr::fit_shape_prior(c.template_mesh, prior, c.target, c.landmarks, fo);
    TriMesh start = fit.mesh;
    start.V = fit.alignment.apply(fit.mesh.V);
    const Eigen::MatrixX3d guard = fit.alignment.apply(c.template_mesh.V);
    sr::RegistrationResult r;
    if (part == sa::Part::Face) {
      auto o = sr::LaplacianRegistrationOptions::after_prior();
      o.correspondences.match_boundaries = true;
      o.fold_reference = guard;
      if (g_face_iterations > 0) o.iterations_per_stage = g_face_iterations;
      if (g_face_ed_iterations > 0) o.embedded_iterations = g_face_ed_iterations;
      o.separable_preconditioner = g_separable;
      r = sr::register_laplacian(start, c.target, c.landmarks, o);
    } else {
      auto o = part == sa::Part::Maxilla ? sr::EmbeddedDeformationOptions::maxilla()
                                         : sr::EmbeddedDeformationOptions::mandible();
      o.node_spacing_mm = sr::bone_schedule_after_prior(part == sa::Part::Maxilla);
      o.align_landmarks = false;
      o.fold_reference = guard;
      o.separable_preconditioner = g_separable;
      r = sr::register_embedded_deformation(start, c.target, c.landmarks, o);
    }
    const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    benchmark::DoNotOptimize(r.mesh.V.data());
    state.counters["process_cpu_s"] = process_cpu_seconds() - cpu0;
    state.counters["fit_s"] = fit.seconds;
    state.counters["total_s"] = total;
    for (size_t s = 0; s < r.stages.size(); ++s) state.counters["stage" + std::to_string(s) + "_s"] = r.stages[s].seconds;
    state.counters["components"] = prior.components();
    state.counters["mean_corr_mm"] = sculptor::pointwise_distances(r.mesh.V, c.truth.V).mean();
    state.counters["mean_surface_mm"] = sculptor::surface_distances(r.mesh.V, c.target).mean();
    state.counters["flipped"] = sculptor::triangle_quality(r.mesh.V, guard, c.template_mesh.F).flipped;
  }
  state.counters["template_vertices"] = static_cast<double>(c.template_mesh.V.rows());
  state.counters["target_vertices"] = static_cast<double>(c.target.V.rows());
}
BENCHMARK_CAPTURE(BM_RegisterPrior, mandible, sa::Part::Mandible)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_RegisterPrior, maxilla, sa::Part::Maxilla)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_RegisterPrior, face, sa::Part::Face)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

BENCHMARK_CAPTURE(BM_Register, mandible, sa::Part::Mandible)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Register, maxilla, sa::Part::Maxilla)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK_CAPTURE(BM_Register, face, sa::Part::Face)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

// One line per run: part,method,subject,state,corr_mm,surface_mm,landmark_mm,flipped,degenerate,seconds
void print_run(std::FILE* out, const char* part, const char* method, int seed, int state,
               const RegistrationCase& c, const sr::RegistrationResult& r) {
  const double corr = sculptor::pointwise_distances(r.mesh.V, c.truth.V).mean();
  const double surface = sculptor::surface_distances(r.mesh.V, c.target).mean();
  Eigen::MatrixX3d a(c.landmark_vertices.size(), 3), b(c.landmark_vertices.size(), 3);
  for (Eigen::Index i = 0; i < c.landmark_vertices.size(); ++i) {
    a.row(i) = r.mesh.V.row(c.landmark_vertices(i));
    b.row(i) = c.truth.V.row(c.landmark_vertices(i));
  }
  const double landmark = sculptor::pointwise_distances(a, b).mean();
  const auto q = sculptor::triangle_quality(r.mesh.V, r.initial_alignment.apply(c.template_mesh.V),
                                            c.template_mesh.F);
  std::fprintf(out, "%s,%s,%d,%s,%.4f,%.4f,%.4f,%d,%d,%.3f\n", part, method, seed,
               state == 0 ? "pre" : "post", corr, surface, landmark, q.flipped, q.degenerate,
               r.seconds);
  std::fflush(out);
}

struct TableOptions {
  int subjects = 20, first_seed = 100;
  // Shape prior (methods "prior", "prioronly"): PCA of prior_subjects training subjects x
  // pre/post from seeds prior_first_seed.., disjoint from the test seeds.
  int prior_subjects = 100, prior_first_seed = 1000, prior_components = 80;
  double prior_lambda = 1e-3;
  std::vector<double> prior_bone_sigma, prior_face_ed;  // stages after the fit (empty: refined)
  bool prior_face_ed_set = false;
  bool prior_guard_original = true;
  bool prior_fit_repair = false;  // the stages' guard repairs (for "prioronly": on)  // fold guard of the stages after the fit: original template or the fit
  bool coarse = true, face_only = false, mean_template = true;
  std::string methods = "rigid,nicp,paper,ours";
  std::string csv;
  std::string parts;  // empty = all
};

int run_table(const TableOptions& t) {
  const sa::AnatomyOptions opts{t.coarse ? sa::AnatomyResolution::coarse() : sa::AnatomyResolution{}, 0, {}};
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
  sr::ShapePrior priors[3];
  if (wants("prior") || wants("prioronly") || wants("priorpaper")) {
    SCULPTOR_CHECK(t.prior_first_seed >= t.first_seed + t.subjects || t.prior_first_seed + t.prior_subjects <= t.first_seed,
                   sculptor::InvalidArgument, "bench_registration: prior seeds overlap the test seeds");
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Eigen::MatrixX3d> shapes[3];
    for (int k = 0; k < t.prior_subjects; ++k) {
      const auto seed = static_cast<std::uint64_t>(t.prior_first_seed + k);
      const sa::Subject pre = sa::generate_subject(sa::sample_params(seed), opts);
      const sa::Subject post = sa::apply_surgery(pre, sa::sample_plan(seed, sa::measure(pre)));
      for (int p = 0; p < 3; ++p) {
        shapes[p].push_back(sculptor::test::part_mesh(pre, parts[p]).V);
        shapes[p].push_back(sculptor::test::part_mesh(post, parts[p]).V);
      }
    }
    for (int p = 0; p < 3; ++p) priors[p] = sr::build_shape_prior(shapes[p], t.prior_components);
    std::fprintf(stderr, "table: shape prior from seeds %d..%d (pre/post): %d / %d / %d components in %.1f s\n",
                 t.prior_first_seed, t.prior_first_seed + t.prior_subjects - 1, priors[0].components(),
                 priors[1].components(), priors[2].components(),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  // stages: 0 = the fit alone, 1 = + refined stages, 2 = + the paper's stages
  auto run_prior = [&](const RegistrationCase& c, int p, int stages) {
    sr::ShapePriorFitOptions fo;
    fo.lambda_shape = t.prior_lambda;
    fo.repair_folds = t.prior_fit_repair || stages == 0;
    if (parts[p] == sa::Part::Face) fo.correspondences.match_boundaries = true;
    const sr::ShapePriorFit fit = sr::fit_shape_prior(c.template_mesh, priors[p], c.target, c.landmarks, fo);
    sr::RegistrationResult r;
    if (stages == 0) {
      r.mesh = fit.mesh;
      r.mesh.V = fit.alignment.apply(fit.mesh.V);
      r.initial_alignment = fit.alignment;
    } else {
      // The non-rigid stages start from the fit in the scan's frame (no second Procrustes);
      // the fold guard measures against the original template (or, --prior-guard fit, the fit).
      TriMesh start = fit.mesh;
      start.V = fit.alignment.apply(fit.mesh.V);
      const Eigen::MatrixX3d guard =
          t.prior_guard_original ? fit.alignment.apply(c.template_mesh.V) : Eigen::MatrixX3d();
      if (parts[p] != sa::Part::Face) {
        auto o = parts[p] == sa::Part::Maxilla ? sr::EmbeddedDeformationOptions::maxilla()
                                               : sr::EmbeddedDeformationOptions::mandible();
        if (!t.prior_bone_sigma.empty()) o.node_spacing_mm = t.prior_bone_sigma;
        else if (stages == 1) o.node_spacing_mm = sr::bone_schedule_after_prior(parts[p] == sa::Part::Maxilla);
        o.align_landmarks = false;
        o.fold_reference = guard;
        r = sr::register_embedded_deformation(start, c.target, c.landmarks, o);
      } else {
        auto o = stages == 1 ? sr::LaplacianRegistrationOptions::after_prior() : sr::LaplacianRegistrationOptions{};
        if (t.prior_face_ed_set) o.embedded_spacing_mm = t.prior_face_ed;
        if (stages == 1) o.correspondences.match_boundaries = true;
        o.align_landmarks = false;
        o.fold_reference = guard;
        if (g_face_iterations > 0) o.iterations_per_stage = g_face_iterations;
      if (g_face_ed_iterations > 0) o.embedded_iterations = g_face_ed_iterations;
        r = sr::register_laplacian(start, c.target, c.landmarks, o);
      }
      r.initial_alignment = fit.alignment;
    }
    r.seconds += fit.seconds;
    if (std::getenv("BENCH_STAGES")) {
      std::fprintf(stderr, "  prior fit: %d it, %d folds repaired, %.3f mm\n", fit.iterations, fit.folds_repaired, fit.mean_distance_mm);
      for (const auto& st : r.stages)
        std::fprintf(stderr, "  %s: %d it, mean %.3f mm, folds %d/%d, %.2f s\n", st.name.c_str(), st.iterations,
                     st.mean_distance_mm, st.folds_repaired, st.folds_left, st.seconds);
    }
    return r;
  };
  for (int k = 0; k < t.subjects; ++k) {
    const int seed = t.first_seed + k;
    const sa::Subject pre = sa::generate_subject(sa::sample_params(static_cast<std::uint64_t>(seed)), opts);
    const sa::Subject post = sa::apply_surgery(pre, sa::sample_plan(static_cast<std::uint64_t>(seed), sa::measure(pre)));
    for (int state = 0; state < 2; ++state) {
      const sa::Subject& target = state == 0 ? pre : post;
      for (int p = t.face_only ? 2 : 0; p < 3; ++p) {
        if (!t.parts.empty() && ("," + t.parts + ",").find(std::string(",") + part_names[p] + ",") == std::string::npos) continue;
        const int nv = static_cast<int>(sculptor::test::part_mesh(templ, parts[p]).V.rows());
        const auto c = sculptor::test::make_case(templ, target, parts[p], 2 * nv, 0.02, 0.0,
                                                 static_cast<std::uint64_t>(seed) * 2 + static_cast<std::uint64_t>(state));
        if (wants("rigid")) print_run(out, part_names[p], "rigid", seed, state, c, run_rigid(c));
        if (wants("nicp")) print_run(out, part_names[p], "nicp", seed, state, c, sr::register_nicp(c.template_mesh, c.target, c.landmarks));
        if (wants("paper")) print_run(out, part_names[p], "paper", seed, state, c, run_paper(c, parts[p], false));
        if (wants("ours")) print_run(out, part_names[p], "ours", seed, state, c, run_paper(c, parts[p], true));
        if (wants("truth")) {  // the ground truth itself: its flips against the template
          sr::RegistrationResult r;
          r.mesh = c.truth;
          print_run(out, part_names[p], "truth", seed, state, c, r);
        }
        if (wants("prioronly")) print_run(out, part_names[p], "prioronly", seed, state, c, run_prior(c, p, 0));
        if (wants("prior")) print_run(out, part_names[p], "prior", seed, state, c, run_prior(c, p, 1));
        if (wants("priorpaper")) print_run(out, part_names[p], "priorpaper", seed, state, c, run_prior(c, p, 2));
      }
      std::fprintf(stderr, "table: subject %d (%d/%d) %s done\n", seed, k + 1, t.subjects, state == 0 ? "pre" : "post");
    }
  }
  if (out != stdout) std::fclose(out);
  return 0;
}

std::vector<double> parse_list(const std::string& s) {  // "8,5,3,2"; "none" = empty
  std::vector<double> v;
  if (s == "none") return v;
  size_t a = 0;
  while (a < s.size()) {
    size_t b = s.find(',', a);
    if (b == std::string::npos) b = s.size();
    v.push_back(std::atof(s.substr(a, b - a).c_str()));
    a = b + 1;
  }
  return v;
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
    else if (a == "--parts" && has) t.parts = argv[++i];
    else if (a == "--prior-subjects" && has) t.prior_subjects = std::atoi(argv[++i]);
    else if (a == "--prior-first-seed" && has) t.prior_first_seed = std::atoi(argv[++i]);
    else if (a == "--prior-components" && has) t.prior_components = std::atoi(argv[++i]);
    else if (a == "--prior-lambda" && has) t.prior_lambda = std::atof(argv[++i]);
    else if (a == "--prior-fit-repair" && has) t.prior_fit_repair = std::atoi(argv[++i]) != 0;
    else if (a == "--prior-guard" && has) t.prior_guard_original = std::strcmp(argv[++i], "fit") != 0;
    else if (a == "--prior-bone-sigma" && has) t.prior_bone_sigma = parse_list(argv[++i]);
    else if (a == "--prior-face-ed" && has) { t.prior_face_ed = parse_list(argv[++i]); t.prior_face_ed_set = true; }
    else if (a == "--ours") g_ours = true;
    else if (a == "--no-separable") g_separable = false;
    else if (a == "--face-iterations" && has) g_face_iterations = std::atoi(argv[++i]);
    else if (a == "--face-ed-iterations" && has) g_face_ed_iterations = std::atoi(argv[++i]);
  }
  if (table) return run_table(t);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
