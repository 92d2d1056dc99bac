// `sculptor fit`: the model's identity (and with --pose its jaw pose) fitted to a registered scan.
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
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/model/mesh_export.hpp"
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
      "fit", "Fit shape and trait (and with --pose the jaw pose) to a registered scan");
  cmd->footer(
      "SCAN_DIR holds the scan's parts in the model's topology, one mesh per part\n"
      "(<part>.ply/.obj/.stl: mandible, maxilla, face; e.g. a dataset scan folder or the output "
      "of\n"
      "`sculptor forward --meshes`). The parts present are fitted (or those of --parts); the "
      "others\n"
      "are predicted. Energy: mean squared vertex distance + lambda (|beta|^2 + |gamma|^2), "
      "lambda\n"
      "0.08 (paper). Without --pose the jaw stays closed (theta = 0, the exact linear solve); "
      "with\n"
      "--pose the jaw rotation and translation are fitted too (Levenberg-Marquardt), for scans "
      "with\n"
      "the jaw open. OUT.json holds the parameters (`sculptor forward --params` reads it);\n"
      "--report writes the fit's energy, steps and per-part RMS errors as JSON.\n\n"
      "Example:\n  sculptor fit scans/042/open --model model.npz --parts face --pose -o "
      "params.json "
      "--report fit.json --meshes fitted");
  struct Options {
    std::string model, scan, out, report, meshes, format = "obj";
    std::vector<std::string> parts;
    bool pose = false, no_translation = false;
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
  cmd->add_option("--report", o->report, "Also write the fit's report (.json)");
  cmd->add_option("--meshes", o->meshes, "Also write the fitted part meshes into this folder");
  cmd->add_option("--format", o->format, "Mesh format")
      ->check(CLI::IsMember({"obj", "ply", "stl", "glb"}));
  return [o] {
    const auto t0 = std::chrono::steady_clock::now();
    const SculptorModel model = load_model_or_default(o->model);
    const int V = model.num_vertices();
    Eigen::VectorXd y = Eigen::VectorXd::Constant(3 * V, std::nan(""));
    std::vector<std::string> present;
    for (const ModelPart& part : model.parts) {
      const fs::path file = find_part_file(o->scan, part.name);
      if (file.empty()) continue;
      const TriMesh mesh = io::read_mesh(file);
      SCULPTOR_CHECK(mesh.num_vertices() == part.num_vertices, FormatError,
                     "{}: {} vertices, the model's {} has {} (the scan must be registered to the "
                     "model's topology)",
                     file.string(), mesh.num_vertices(), part.name, part.num_vertices);
      SCULPTOR_CHECK(mesh.V.allFinite(), FormatError, "{}: vertex coordinates are not finite",
                     file.string());
      for (int v = 0; v < part.num_vertices; ++v)
        y.segment<3>(3 * (part.first_vertex + v)) = mesh.V.row(v).transpose();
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
    ModelParams params;
    Eigen::VectorXd fitted;
    double energy = 0;
    int iterations = 0;
    if (o->pose) {
      PoseFitOptions po;
      po.jaw_translation = !o->no_translation;
      const PoseFitResult r = PoseFitter(model, fo, po).fit(y);
      params = r.params();
      fitted = r.vertices;
      energy = r.energy;
      iterations = r.iterations;
    } else {
      SCULPTOR_CHECK(!o->no_translation, InvalidArgument, "--no-jaw-translation needs --pose");
      const FitResult r = LinearFitter(model, fo).fit(y);
      params.shape = r.shape.cast<float>();
      params.trait = r.trait.cast<float>();
      fitted = r.vertices;
    }
    nlohmann::json report;
    report["fitted_parts"] = fo.parts;
    report["pose"] = o->pose;
    report["lambda"] = o->lambda;
    if (o->pose) {
      report["energy"] = energy;
      report["iterations"] = iterations;
      report["jaw_rotation_deg"] =
          params.jaw_rot.cast<double>().norm() * 180.0 / 3.14159265358979323846;
    }
    for (const std::string& name : present) {
      const ModelPart& part = model.parts[static_cast<std::size_t>(model.find_part(name))];
      const Eigen::Index r0 = 3 * part.first_vertex, n = 3 * part.num_vertices;
      const double rms =
          std::sqrt((fitted.segment(r0, n) - y.segment(r0, n)).squaredNorm() / part.num_vertices);
      report["rms_mm"][name] = rms;
      spdlog::info("fit: {} RMS {:.3f} mm ({})", name, rms,
                   std::find(fo.parts.begin(), fo.parts.end(), name) != fo.parts.end()
                       ? "fitted"
                       : "predicted");
    }
    write_bytes_atomic(o->out, params_to_json(params).dump(2) + "\n");
    if (!o->report.empty()) write_bytes_atomic(o->report, report.dump(2) + "\n");
    if (!o->meshes.empty()) {
      const Eigen::VectorXf vf = fitted.cast<float>();
      write_part_meshes(o->meshes, model, vf.data(), io::mesh_format_from_name(o->format));
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spdlog::info("fit: {} parts fitted{}, {:.2f} s -> {}", fo.parts.size(),
                 o->pose ? fmt::format(", jaw {:.2f} deg in {} steps",
                                       report["jaw_rotation_deg"].get<double>(), iterations)
                         : std::string(),
                 s, o->out);
    return 0;
  };
}

}  // namespace sculptor::cli
