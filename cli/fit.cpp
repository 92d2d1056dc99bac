// `sculptor fit`: the model's identity (and with --pose its jaw pose) fitted to a scan: a
// registered one (the model's topology: vertex-to-vertex), or any mesh per part (closest-point
// iterations, model/mesh_fit.hpp).
#include "sculptor/model/fit.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "commands.hpp"
#include "model_arg.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/landmarks_io.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/model/mesh_export.hpp"
#include "sculptor/model/mesh_fit.hpp"
#include "sculptor/model/params_io.hpp"

namespace sculptor::cli {
namespace fs = std::filesystem;

namespace {

fs::path find_part_file(const fs::path& dir, const std::string& part) {
  for (const char* ext : {".ply", ".obj", ".stl"}) {
    const fs::path p = dir / (part + ext);
    if (fs::exists(p)) return p;
  }
  return {};
}

}  // namespace

Run add_fit(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "fit", "Fit shape and trait (and with --pose the jaw pose) to a scan");
  cmd->footer(
      "SCAN_DIR holds the scan, one mesh per part (<part>.ply/.obj/.stl: mandible, maxilla,\n"
      "face). The parts present are fitted (or those of --parts); the others are predicted.\n"
      "Energy: mean squared vertex distance + lambda (|beta|^2 + |gamma|^2), lambda 0.08\n"
      "(paper). A scan in the model's topology (a dataset scan folder, `sculptor forward\n"
      "--meshes`) is fitted vertex to vertex; any other mesh (a CT pipeline's output, a surface\n"
      "scan) by closest-point iterations, which also place it rigidly (start it near the model\n"
      "frame, or give --landmarks with model landmark names: menton, pogonion, ...). Without\n"
      "--pose the jaw stays closed; with --pose the jaw rotation and translation are fitted too\n"
      "(Levenberg-Marquardt), for scans with the jaw open. OUT.json holds the parameters\n"
      "(`sculptor forward --params` reads them); --report writes the fit's energy, steps,\n"
      "per-part errors (and for closest points the rounds and the scan's placement) as JSON.\n\n"
      "Examples:\n  sculptor fit scans/042/open --model model.npz --parts face --pose -o "
      "params.json --report fit.json --meshes fitted\n"
      "  sculptor fit ct_meshes/ --landmarks ct_meshes/landmarks.json -o params.json");
  struct Options {
    std::string model, scan, out, report, meshes, format = "obj";
    std::vector<std::string> parts;
    std::string landmarks;
    bool pose = false, no_translation = false, closest_point = false, no_rigid = false;
    int num_shape = -1, num_trait = -1;
    double lambda = 0.08;
  };
  auto o = std::make_shared<Options>();
  cmd->add_option("scan", o->scan, "Folder of part meshes")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--model", o->model, kModelHelp);
  cmd->add_option("-o,--output", o->out, "Output parameters .json")->required();
  cmd->add_option("--parts", o->parts, "Parts in the data term (default: those in SCAN_DIR)")
      ->delimiter(',');
  cmd->add_flag("--pose", o->pose, "Also fit the jaw pose (rotation + translation)");
  cmd->add_flag("--no-jaw-translation", o->no_translation,
                "With --pose: fit the jaw rotation only");
  cmd->add_option("--num-shape", o->num_shape, "Leading shape components (-1 = all)");
  cmd->add_option("--num-trait", o->num_trait, "Leading trait components (-1 = all)");
  cmd->add_option("--lambda", o->lambda, "Regularisation lambda_b = lambda_g (paper: 0.08)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--closest-point", o->closest_point,
               "Fit by closest points even when the scan is in the model's topology");
  cmd->add_option("--landmarks", o->landmarks,
                  "Scan landmarks (.json/.mrk.json/.fcsv/.csv) for the closest-point fit's rigid "
                  "start")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--no-rigid", o->no_rigid,
                "Closest points: keep the scan's placement fixed (it is in the model frame)");
  cmd->add_option("--report", o->report, "Also write the fit's report (.json)");
  cmd->add_option("--meshes", o->meshes, "Also write the fitted part meshes into this folder");
  cmd->add_option("--format", o->format, "Mesh format")
      ->check(CLI::IsMember({"obj", "ply", "stl", "glb"}));
  return [o] {
    const auto t0 = std::chrono::steady_clock::now();
    const SculptorModel model = load_model_or_default(o->model);
    const int V = model.num_vertices();
    std::vector<std::string> present;
    std::vector<ScanSurface> surfaces;
    std::vector<fs::path> files;
    bool registered = !o->closest_point;
    for (const ModelPart& part : model.parts) {
      const fs::path file = find_part_file(o->scan, part.name);
      if (file.empty()) continue;
      const TriMesh mesh = io::read_mesh(file);
      SCULPTOR_CHECK(mesh.V.allFinite(), FormatError, "{}: vertex coordinates are not finite",
                     file.string());
      if (mesh.num_vertices() != part.num_vertices) {
        if (registered)
          spdlog::info("fit: {} has {} vertices, the model's {} {}: not in the model's topology, "
                       "fitting by closest points",
                       file.string(), mesh.num_vertices(), part.name, part.num_vertices);
        registered = false;
      }
      surfaces.push_back({part.name, mesh.V, mesh.F});
      files.push_back(file);
      present.push_back(part.name);
    }
    SCULPTOR_CHECK(!present.empty(), IoError,
                   "{}: no part mesh of the model (mandible, maxilla, "
                   "face as .ply, .obj or .stl)",
                   o->scan);
    FitOptions fo;
    fo.parts = o->parts.empty() ? present : o->parts;
    for (const std::string& p : fo.parts)
      SCULPTOR_CHECK(std::find(present.begin(), present.end(), p) != present.end(), IoError,
                     "--parts: {} has no {} mesh", o->scan, p);
    fo.num_shape = o->num_shape;
    fo.num_trait = o->num_trait;
    fo.lambda_shape = fo.lambda_trait = o->lambda;
    SCULPTOR_CHECK(!o->no_translation || o->pose, InvalidArgument,
                   "--no-jaw-translation needs --pose");
    SCULPTOR_CHECK(!registered || (o->landmarks.empty() && !o->no_rigid), InvalidArgument,
                   "--landmarks and --no-rigid are for the closest-point fit: {} is in the model's "
                   "topology (add --closest-point to fit it by closest points)",
                   o->scan);
    PoseFitOptions po;
    po.jaw_translation = !o->no_translation;
    ModelParams params;
    Eigen::VectorXd fitted;
    nlohmann::json report;
    report["fitted_parts"] = fo.parts;
    report["pose"] = o->pose;
    report["lambda"] = o->lambda;
    report["correspondence"] = registered ? "vertex" : "closest_point";
    if (registered) {
      Eigen::VectorXd y = Eigen::VectorXd::Constant(3 * V, std::nan(""));
      for (const ScanSurface& sf : surfaces) {
        const ModelPart& part = model.parts[static_cast<std::size_t>(model.find_part(sf.part))];
        for (int v = 0; v < part.num_vertices; ++v)
          y.segment<3>(3 * (part.first_vertex + v)) = sf.V.row(v).transpose();
      }
      if (o->pose) {
        const PoseFitResult r = PoseFitter(model, fo, po).fit(y);
        params = r.params();
        fitted = r.vertices;
        report["energy"] = r.energy;
        report["iterations"] = r.iterations;
      } else {
        const FitResult r = LinearFitter(model, fo).fit(y);
        params.shape = r.shape.cast<float>();
        params.trait = r.trait.cast<float>();
        fitted = r.vertices;
      }
      for (const ScanSurface& sf : surfaces) {
        const ModelPart& part = model.parts[static_cast<std::size_t>(model.find_part(sf.part))];
        const Eigen::Index r0 = 3 * part.first_vertex, n = 3 * part.num_vertices;
        const double rms = std::sqrt((fitted.segment(r0, n) - y.segment(r0, n)).squaredNorm() /
                                     part.num_vertices);
        report["rms_mm"][sf.part] = rms;
        spdlog::info("fit: {} RMS {:.3f} mm ({})", sf.part, rms,
                     std::find(fo.parts.begin(), fo.parts.end(), sf.part) != fo.parts.end()
                         ? "fitted"
                         : "predicted");
      }
    } else {
      std::vector<ScanSurface> observed;
      for (std::size_t i = 0; i < surfaces.size(); ++i) {
        if (std::find(fo.parts.begin(), fo.parts.end(), surfaces[i].part) == fo.parts.end())
          continue;
        SCULPTOR_CHECK(surfaces[i].F.rows() > 0, FormatError,
                       "{}: no triangles (a closest-point fit needs a surface)", files[i].string());
        observed.push_back(surfaces[i]);
      }
      MeshFitOptions mo;
      mo.pose = o->pose;
      mo.rigid = !o->no_rigid;
      if (!o->landmarks.empty()) {
        const int n = landmark_alignment(model, io::read_landmarks(o->landmarks),
                                         mo.initial_rotation, mo.initial_translation);
        spdlog::info("fit: rigid start from {} landmarks of {}", n, o->landmarks);
      }
      const MeshFitResult r = fit_to_surfaces(model, observed, fo, po, mo);
      params = r.fit.params();  // the jaw pose stays zero without --pose
      fitted = r.fit.vertices;
      report["energy"] = r.fit.energy;
      report["rounds"] = r.rounds.size();
      report["converged"] = r.converged;
      for (const MeshFitRound& rd : r.rounds)
        report["round_rms_mm"].push_back(rd.rms_mm);
      for (int a = 0; a < 3; ++a)
        report["scan_to_model"]["rotation"].push_back(
            {r.rotation(a, 0), r.rotation(a, 1), r.rotation(a, 2)});
      report["scan_to_model"]["translation_mm"] = {r.translation(0), r.translation(1),
                                                   r.translation(2)};
      for (const MeshFitPart& p : r.parts) {
        report["parts"][p.name] = {{"model_to_scan_rms_mm", p.model_to_scan_rms_mm},
                                   {"model_to_scan_max_mm", p.model_to_scan_max_mm},
                                   {"scan_to_model_rms_mm", p.scan_to_model_rms_mm},
                                   {"scan_to_model_max_mm", p.scan_to_model_max_mm},
                                   {"matched_vertices", p.matched},
                                   {"vertices", p.vertices}};
        spdlog::info("fit: {} surface distance model->scan RMS {:.3f} mm ({} of {} vertices "
                     "matched), scan->model RMS {:.3f} mm",
                     p.name, p.model_to_scan_rms_mm, p.matched, p.vertices,
                     p.scan_to_model_rms_mm);
      }
      spdlog::info("fit: {} closest-point rounds ({}), RMS {:.3f} -> {:.3f} mm", r.rounds.size(),
                   r.converged ? "converged" : "round limit", r.rounds.front().rms_mm,
                   r.rounds.back().rms_mm);
    }
    if (o->pose)
      report["jaw_rotation_deg"] =
          params.jaw_rot.cast<double>().norm() * 180.0 / 3.14159265358979323846;
    write_bytes_atomic(o->out, params_to_json(params).dump(2) + "\n");
    if (!o->report.empty()) write_bytes_atomic(o->report, report.dump(2) + "\n");
    if (!o->meshes.empty()) {
      const Eigen::VectorXf vf = fitted.cast<float>();
      write_part_meshes(o->meshes, model, vf.data(), io::mesh_format_from_name(o->format));
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spdlog::info("fit: {} parts fitted{}, {:.2f} s -> {}", fo.parts.size(),
                 o->pose ? fmt::format(", jaw {:.2f} deg", report["jaw_rotation_deg"].get<double>())
                         : std::string(),
                 s, o->out);
    return 0;
  };
}

}  // namespace sculptor::cli
