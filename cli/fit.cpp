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
#include "sculptor/sculptor.hpp"

namespace sculptor::cli {
namespace fs = std::filesystem;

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
    bool pose = false, no_translation = false, closest_point = false, no_rigid = false, json = false;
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
  cmd->add_flag("--json", o->json, "Print the fitted parameters and the report as JSON");
  cmd->add_option("--meshes", o->meshes,
                  "Also write the fitted part meshes into this folder (with the model's landmarks on them, "
                  "landmarks.mrk.json)");
  cmd->add_option("--format", o->format, "Mesh format")
      ->check(CLI::IsMember({"obj", "ply", "stl", "glb"}));
  return [o] {
    const SculptorModel model = load_model_or_default(o->model);
    Scan scan = read_scan(o->scan);
    if (!o->landmarks.empty()) scan.landmarks = io::read_landmarks(o->landmarks);
    HeadFitOptions fo;
    fo.method = o->closest_point ? FitMethod::ClosestPoint : FitMethod::Auto;
    fo.parts = o->parts;
    fo.pose = o->pose;
    fo.jaw_translation = !o->no_translation;
    SCULPTOR_CHECK(!o->no_translation || o->pose, InvalidArgument, "--no-jaw-translation needs --pose");
    fo.lambda = o->lambda;
    fo.num_shape = o->num_shape;
    fo.num_trait = o->num_trait;
    fo.place = !o->no_rigid;
    fo.closest_point.rigid = !o->no_rigid;
    bool topology = true;
    for (const auto& [name, mesh] : scan.parts)
      topology = topology && mesh.num_vertices() == model.parts[static_cast<std::size_t>(model.find_part(name))].num_vertices;
    SCULPTOR_CHECK(!(topology && !o->closest_point) || (o->landmarks.empty() && !o->no_rigid), InvalidArgument,
                   "--landmarks and --no-rigid are for the closest-point fit: {} is in the model's "
                   "topology (add --closest-point to fit it by closest points)",
                   o->scan);
    if (topology && !o->closest_point) scan.landmarks.reset();  // a landmarks file beside a registered scan
    const HeadFit r = fit(model, scan, fo);
    write_bytes_atomic(o->out, params_to_json(r.params).dump(2) + "\n");
    if (!o->report.empty()) write_bytes_atomic(o->report, r.report.dump(2) + "\n");
    if (!o->meshes.empty()) {
      const Eigen::VectorXf vf = r.vertices.cast<float>();
      write_part_meshes(o->meshes, model, vf.data(), io::mesh_format_from_name(o->format));
      if (r.landmarks.points.rows() > 0) io::write_landmarks(fs::path(o->meshes) / "landmarks.mrk.json", r.landmarks);
    }
    spdlog::info("fit: {} parts fitted ({}, {}){}, {:.2f} s -> {}", r.report["fitted_parts"].size(), r.method,
                 r.placement,
                 o->pose ? fmt::format(", jaw {:.2f} deg", r.report["jaw_rotation_deg"].get<double>()) : std::string(),
                 r.seconds, o->out);
    if (o->json) fmt::print("{}\n", nlohmann::json{{"params", params_to_json(r.params)}, {"report", r.report}}.dump(2));
    return 0;
  };
}

}  // namespace sculptor::cli
