#include <fmt/format.h>

#include "commands.hpp"
#include "dataset_arg.hpp"
#include "sculptor/learning/learn.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor::cli {

Run add_learn(CLI::App& app) {
  auto* cmd = app.add_subcommand("learn", "Learn a model (T, S, D, W) from registered pre/post scans");
  cmd->footer(
      "Shape S and template T: PCA of the post-op scans; trait D: PCA of post - pre (paper,\n"
      "\"Parameter Learning\"). --variant simple learns the SCULPTOR-SIMPLE ablation (every scan\n"
      "as shape, no trait). W is assigned by rule and P is zero (the model file says so).\n\n"
      "Examples:\n"
      "  sculptor synth population --subjects 72 -o lucy && sculptor learn lucy -o lucy.npz\n"
      "  sculptor learn synthetic:72:coarse --shape 40 --trait 20 -o small.npz");
  struct Opts {
    std::string data, out, variant = "sculptor";
    int shape = 50, trait = 10;
    std::string expressions;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("dataset", o->data, kDatasetHelp)->required();
  cmd->add_option("-o,--output", o->out, "Model file to write (.npz)")->required();
  cmd->add_option("--variant", o->variant, "sculptor or simple")->check(CLI::IsMember({"sculptor", "simple"}));
  cmd->add_option("--shape", o->shape, "Shape components (-1 = all the data gives)");
  cmd->add_option("--trait", o->trait, "Trait components (-1 = all)");
  cmd->add_option("--expressions", o->expressions,
                  "ICT-FaceKit folder: transfer its 53 expressions as E (e.g. ../shared/data/ict-facekit)")
      ->check(CLI::ExistingDirectory);
  return [=] {
    const learning::RegisteredDataset data = load_dataset_arg(o->data);
    learning::LearnOptions lo;
    lo.variant = o->variant == "simple" ? learning::ModelVariant::Simple : learning::ModelVariant::Sculptor;
    lo.num_shape = o->shape;
    lo.num_trait = o->trait;
    lo.name = o->variant == "simple" ? "sculptor-simple" : "sculptor-learned";
    lo.expressions_from = o->expressions;
    const SculptorModel m = learning::learn_model(data, lo);
    save_model(o->out, m);
    fmt::print("{}: {} vertices, {} shape + {} trait components; {}\n", o->out, m.num_vertices(),
               m.num_shape(), m.num_trait(), m.provenance);
    return 0;
  };
}

}  // namespace sculptor::cli
