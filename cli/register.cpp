#include <spdlog/spdlog.h>

#include <algorithm>
#include <map>
#include <sstream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/io/landmarks_io.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/embedded_deformation.hpp"
#include "sculptor/registration/icp.hpp"
#include "sculptor/registration/laplacian_registration.hpp"
#include "sculptor/registration/metrics.hpp"
#include "sculptor/registration/nicp.hpp"

namespace sculptor::cli {
namespace {

namespace sr = registration;

constexpr double kLandmarkOffSurfaceMm = 1.0;

struct RegisterOptions {
  std::string templ, target, lm_template, lm_target, part = "mandible", method = "paper", out,
      report, reg_scalar;
  double target_scale = 1.0;
  bool allow_nonmanifold = false;
  bool face_coarse_ed = false;
  std::string stiff_landmarks;
  double stiff_radius_mm = 15.0;
  int threads = 0;
};

nlohmann::json stats_json(const sr::DistanceStats& s) {
  return {{"mean_mm", s.mean_mm}, {"rms_mm", s.rms_mm}, {"median_mm", s.median_mm},
          {"p95_mm", s.p95_mm},   {"max_mm", s.max_mm}, {"count", s.count}};
}

// Landmarks present in both files, matched by name.
sr::LandmarkPairs match_landmarks(const TriMesh& templ, const RegisterOptions& o,
                                  std::vector<std::string>& names) {
  sr::LandmarkPairs pairs;
  if (o.lm_template.empty() && o.lm_target.empty()) return pairs;
  SCULPTOR_CHECK(!o.lm_template.empty() && !o.lm_target.empty(), InvalidArgument,
                 "register: give both --landmarks-template and --landmarks-target, or neither");
  const io::LandmarkSet a = io::read_landmarks(o.lm_template);
  const io::LandmarkSet b = io::read_landmarks(o.lm_target);
  std::map<std::string, Eigen::Index> in_b;
  for (size_t i = 0; i < b.names.size(); ++i) in_b[b.names[i]] = static_cast<Eigen::Index>(i);
  Eigen::MatrixX3d on_template(0, 3);
  for (size_t i = 0; i < a.names.size(); ++i) {
    const auto it = in_b.find(a.names[i]);
    if (it == in_b.end()) continue;
    names.push_back(a.names[i]);
    on_template.conservativeResize(on_template.rows() + 1, 3);
    on_template.bottomRows(1) = a.points.row(static_cast<Eigen::Index>(i));
    pairs.on_target.conservativeResize(pairs.on_target.rows() + 1, 3);
    pairs.on_target.bottomRows(1) = b.points.row(it->second) * o.target_scale;
  }
  // A landmark file may hold every part's landmarks: keep those on this template's surface.
  const Eigen::VectorXd off = sr::surface_distances(on_template, templ);
  sr::LandmarkPairs kept;
  std::vector<std::string> kept_names;
  Eigen::MatrixX3d kept_template(0, 3);
  for (Eigen::Index i = 0; i < off.size(); ++i) {
    if (off(i) > kLandmarkOffSurfaceMm) continue;
    kept_names.push_back(names[static_cast<size_t>(i)]);
    kept_template.conservativeResize(kept_template.rows() + 1, 3);
    kept_template.bottomRows(1) = on_template.row(i);
    kept.on_target.conservativeResize(kept.on_target.rows() + 1, 3);
    kept.on_target.bottomRows(1) = pairs.on_target.row(i);
  }
  spdlog::info("register: {} landmarks matched by name, {} on the template surface", names.size(),
               kept_names.size());
  names = kept_names;
  SCULPTOR_CHECK(names.size() >= 3, InvalidArgument,
                 "register: {} and {} share {} landmark names within {} mm of the template "
                 "surface; at least 3 are needed",
                 o.lm_template, o.lm_target, names.size(), kLandmarkOffSurfaceMm);
  kept.on_template = sr::locate_on_surface(templ, kept_template);
  return kept;
}

int run_register(const RegisterOptions& o) {
  for (const std::string& path : {o.out, o.report}) {
    if (path.empty()) continue;
    const auto parent = std::filesystem::path(path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent);
  }
  TriMesh templ = io::read_mesh(o.templ);
  TriMesh target = io::read_mesh(o.target);
  SCULPTOR_CHECK(o.target_scale > 0, InvalidArgument, "--target-scale must be > 0");
  target.V *= o.target_scale;
  sr::check_registration_mesh(templ, o.templ.c_str());
  sr::check_registration_mesh(target, o.target.c_str(), o.allow_nonmanifold);
  std::vector<std::string> names;
  const sr::LandmarkPairs lm = match_landmarks(templ, o, names);
  Eigen::VectorXd reg_weights;
  if (!o.reg_scalar.empty()) {
    const auto it = templ.vertex_scalars.find(o.reg_scalar);
    SCULPTOR_CHECK(it != templ.vertex_scalars.end(), InvalidArgument,
                   "{}: no per-vertex property '{}' for --reg-weights", o.templ, o.reg_scalar);
    reg_weights = it->second;
  }
  // Without landmarks: centroids first, then trimmed rigid ICP, so that the non-rigid stages
  // start close (the scan must then be roughly in the template's frame and orientation).
  sr::SimilarityTransform pre_alignment;
  if (lm.size() == 0) {
    pre_alignment.t = (target.V.colwise().mean() - templ.V.colwise().mean()).transpose();
    sr::IcpOptions icp_opts;
    icp_opts.trim_fraction = 0.7;
    icp_opts.max_normal_angle_deg = 60.0;
    icp_opts.threads = o.threads;
    pre_alignment = sr::icp(templ, target, icp_opts, pre_alignment).transform;
    templ.V = pre_alignment.apply(templ.V);
    spdlog::info("register: no landmarks; aligned by centroids and rigid ICP");
  }
  if (!o.stiff_landmarks.empty()) {
    SCULPTOR_CHECK(!o.lm_template.empty(), InvalidArgument,
                   "--stiff-landmarks needs --landmarks-template");
    const io::LandmarkSet all = io::read_landmarks(o.lm_template);
    Eigen::MatrixX3d centres(0, 3);
    std::stringstream list(o.stiff_landmarks);
    for (std::string name; std::getline(list, name, ',');) {
      const auto it = std::find(all.names.begin(), all.names.end(), name);
      SCULPTOR_CHECK(it != all.names.end(), InvalidArgument,
                     "--stiff-landmarks: {} has no landmark '{}'", o.lm_template, name);
      centres.conservativeResize(centres.rows() + 1, 3);
      centres.bottomRows(1) = all.points.row(it - all.names.begin());
    }
    // With landmarks the template is not pre-aligned: it is still in the landmarks' frame.
    const Eigen::VectorXd w = sr::region_weights(templ.V, centres, o.stiff_radius_mm);
    reg_weights = reg_weights.size() ? Eigen::VectorXd(reg_weights.cwiseMax(w)) : w;
  }
  sr::RegistrationResult r;
  const bool face = o.part == "face";
  if (o.method == "paper") {
    if (face) {
      sr::LaplacianRegistrationOptions opts;
      opts.threads = o.threads;
      opts.correspondences.allow_nonmanifold_target = o.allow_nonmanifold;
      if (o.face_coarse_ed) opts.embedded_spacing_mm = {50.0, 20.0, 8.0};
      r = sr::register_laplacian(templ, target, lm, opts);
    } else {
      auto opts = o.part == "maxilla" ? sr::EmbeddedDeformationOptions::maxilla()
                                      : sr::EmbeddedDeformationOptions::mandible();
      opts.threads = o.threads;
      opts.correspondences.allow_nonmanifold_target = o.allow_nonmanifold;
      r = sr::register_embedded_deformation(templ, target, lm, opts, reg_weights);
    }
  } else if (o.method == "nicp") {
    sr::NicpOptions opts;
    opts.threads = o.threads;
    opts.correspondences.allow_nonmanifold_target = o.allow_nonmanifold;
    r = sr::register_nicp(templ, target, lm, opts);
  } else {  // rigid: landmark Procrustes + trimmed point-to-plane ICP
    r.mesh = templ;
    if (lm.size() >= 3)
      r.initial_alignment = sr::procrustes(
          sr::evaluate_locations(templ.V, templ.F, lm.on_template), lm.on_target);
    const auto icp = sr::icp(templ, target, {.threads = o.threads}, r.initial_alignment);
    r.mesh.V = icp.transform.apply(templ.V);
  }
  SCULPTOR_CHECK(r.mesh.V.allFinite(), NumericalError, "register: non-finite result");
  // Flips are counted against the rigidly aligned template (same frame as the result).
  const TriangleQuality q =
      triangle_quality(r.mesh.V, r.initial_alignment.apply(templ.V), templ.F);
  r.initial_alignment = r.initial_alignment * pre_alignment;
  const Eigen::VectorXd dist = sr::surface_distances(r.mesh.V, target, o.threads);
  TriMesh out = r.mesh;
  out.vertex_scalars.clear();
  out.vertex_scalars["distance_mm"] = dist;
  io::write_mesh(o.out, out);
  const sr::DistanceStats ds = sr::distance_stats(dist);
  spdlog::info("register: {} {} -> {}: mean distance {:.3f} mm, max {:.3f} mm, {:.1f} s",
               o.part, o.method, o.out, ds.mean_mm, ds.max_mm, r.seconds);
  if (!o.report.empty()) {
    nlohmann::json j;
    j["template"] = o.templ;
    j["target"] = o.target;
    j["part"] = o.part;
    j["method"] = o.method;
    j["target_scale"] = o.target_scale;
    j["template_vertices"] = templ.V.rows();
    j["target_vertices"] = target.V.rows();
    j["seconds"] = r.seconds;
    j["surface_distance"] = stats_json(ds);
    j["flipped_triangles"] = q.flipped;
    j["degenerate_triangles"] = q.degenerate;
    j["initial_alignment"] = {{"R", std::vector<double>(r.initial_alignment.R.data(), r.initial_alignment.R.data() + 9)},
                              {"t", {r.initial_alignment.t(0), r.initial_alignment.t(1), r.initial_alignment.t(2)}}};
    if (lm.size() > 0) {
      const Eigen::MatrixX3d moved = sr::evaluate_locations(r.mesh.V, r.mesh.F, lm.on_template);
      const Eigen::VectorXd e = sr::pointwise_distances(moved, lm.on_target);
      nlohmann::json per = nlohmann::json::object();
      for (size_t i = 0; i < names.size(); ++i) per[names[i]] = e(static_cast<Eigen::Index>(i));
      j["landmark_error"] = stats_json(sr::distance_stats(e));
      j["landmark_error_per_name_mm"] = per;
    }
    for (const auto& s : r.stages)
      j["stages"].push_back({{"name", s.name}, {"unknowns", s.unknowns}, {"iterations", s.iterations},
                             {"energy_start", s.energy_start}, {"energy_end", s.energy_end},
                             {"data_energy", s.data_energy}, {"landmark_energy", s.landmark_energy},
                             {"regularisation_energy", s.regularisation_energy},
                             {"mean_distance_mm", s.mean_distance_mm},
                             {"template_matches", s.template_matches}, {"scan_matches", s.scan_matches},
                             {"seconds", s.seconds}, {"correspondence_seconds", s.correspondence_seconds},
                             {"solve_seconds", s.solve_seconds}});
    write_bytes_atomic(o.report, j.dump(2));
  }
  return 0;
}

}  // namespace

Run add_register(CLI::App& app) {
  auto* cmd = app.add_subcommand("register", "Register a template mesh to a scan (mesh)");
  cmd->footer(
      "Landmark Procrustes, then the paper's non-rigid registration: embedded deformation for\n"
      "--part mandible|maxilla (node spacing 50, 20, 8, 2 mm), Laplacian registration for\n"
      "--part face (docs/registration.md). --method nicp or rigid runs a baseline instead.\n"
      "Landmarks are matched by name. The output carries the per-vertex distance to the scan\n"
      "(PLY property distance_mm); --report writes energies per stage, residuals and times.\n\n"
      "Example:\n"
      "  sculptor register --template t/mandible.ply --target scan/mandible.ply \\\n"
      "      --landmarks-template t/landmarks.mrk.json --landmarks-target scan/landmarks.mrk.json \\\n"
      "      --part mandible -o out/mandible.ply --report out/report.json");
  auto o = std::make_shared<RegisterOptions>();
  cmd->add_option("--template", o->templ, "Template mesh (mm)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--target", o->target, "Scan mesh")->required()->check(CLI::ExistingFile);
  cmd->add_option("--landmarks-template", o->lm_template, "Landmarks on the template")
      ->check(CLI::ExistingFile);
  cmd->add_option("--landmarks-target", o->lm_target, "Landmarks on the scan (same names)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--part", o->part, "Which structure")
      ->check(CLI::IsMember({"mandible", "maxilla", "face"}));
  cmd->add_option("--method", o->method, "paper (default), nicp or rigid")
      ->check(CLI::IsMember({"paper", "nicp", "rigid"}));
  cmd->add_option("--target-scale", o->target_scale,
                  "Multiply scan coordinates (and its landmarks) by this, e.g. 10 for cm");
  cmd->add_option("--reg-weights", o->reg_scalar,
                  "Template per-vertex property with E_reg weights (e.g. 50 on orbits and nose)");
  cmd->add_flag("--allow-nonmanifold", o->allow_nonmanifold,
               "Accept a scan with edges shared by more than two triangles");
  cmd->add_flag("--face-coarse-ed", o->face_coarse_ed,
               "Face: embedded deformation (50, 20, 8 mm) before the Laplacian stages (not in "
               "the paper; halves the error for very different faces)");
  cmd->add_option("--stiff-landmarks", o->stiff_landmarks,
                  "Template landmark names (comma-separated) around which E_reg is 50x stronger, "
                  "e.g. orbitale_left,orbitale_right,ANS (the paper: orbits and nose)");
  cmd->add_option("--stiff-radius", o->stiff_radius_mm, "Radius of those regions, mm")
      ->check(CLI::PositiveNumber);
  cmd->add_option("-o,--output", o->out, "Registered mesh")->required();
  cmd->add_option("--report", o->report, "Report JSON");
  cmd->add_option("--threads", o->threads, "Threads (0 = all)")->check(CLI::NonNegativeNumber);
  return [o] { return run_register(*o); };
}

}  // namespace sculptor::cli
