#include <fmt/format.h>

#include "commands.hpp"
#include "dataset_arg.hpp"
#include "model_arg.hpp"
#include "sculptor/eval/report.hpp"

namespace sculptor::cli {

Run add_evaluate(CLI::App& app) {
  auto* cmd = app.add_subcommand("evaluate-model", "Evaluate a model as the paper does (HTML report)");
  cmd->footer(
      "Splits DATASET into training (first) and test (last --test) subjects; writes\n"
      "OUT/index.html with compactness / generalization / specificity curves, the skull-fitting\n"
      "table (SCULPTOR-SIMPLE vs SCULPTOR), face RMSE (shape-only vs shape + trait), missing-bone\n"
      "completion, trait-vs-surgery correlations and renders of the leading trait components;\n"
      "plus report.json, CSV, PNG and SVG files.\n\n"
      "Examples:\n"
      "  sculptor evaluate-model --data synthetic:84 -o report      # built-in model, 72 + 12\n"
      "  sculptor evaluate-model lucy.npz --data lucy --test 12 -o report");
  struct Opts {
    std::string model, data, out;
    int test = 12;
    double lambda = 0.08;
    int render_size = 320;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("model", o->model, kModelHelp);
  cmd->add_option("--data", o->data, kDatasetHelp)->required();
  cmd->add_option("-o,--output", o->out, "Report folder")->required();
  cmd->add_option("--test", o->test, "Test subjects (the last ones)");
  cmd->add_option("--lambda", o->lambda, "Regularisation of the fits (paper: 0.08)");
  cmd->add_option("--render-size", o->render_size, "Pixels per rendered view");
  cmd->add_flag("--json", o->json, "Print a JSON summary (the whole report is OUT/report.json)");
  return [=] {
    const SculptorModel model = load_model_or_default(o->model);
    const learning::RegisteredDataset data = load_dataset_arg(o->data);
    eval::EvaluationOptions eo;
    eo.num_test = o->test;
    eo.lambda = o->lambda;
    eo.render_size = o->render_size;
    const nlohmann::json r = eval::evaluate_model(model, data, o->out, eo);
    const auto& post = r["skull_fitting"]["post"];
    if (o->json) {
      nlohmann::json j = {{"report", (std::filesystem::path(o->out) / "index.html").string()},
                          {"report_json", (std::filesystem::path(o->out) / "report.json").string()},
                          {"seconds", r["seconds"]},
                          {"dataset", r["dataset"]},
                          {"model", r["model"]},
                          {"skull_fitting", r["skull_fitting"]}};
      if (r.contains("face_fitting")) j["face_fitting"] = r["face_fitting"];
      fmt::print("{}\n", j.dump(2));
      return 0;
    }
    fmt::print("{}/index.html: skull fitting (post) SIMPLE {:.3f} mm vs SCULPTOR {:.3f} mm ({:.1f} s)\n",
               o->out, post["simple_mean_mm"]["mean"].get<double>(),
               post["sculptor_mean_mm"]["mean"].get<double>(), r["seconds"].get<double>());
    return 0;
  };
}

}  // namespace sculptor::cli
