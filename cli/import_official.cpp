#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor::cli {

Run add_import_official(CLI::App& app) {
  auto* cmd = app.add_subcommand("import-official",
                                 "Convert the official SCULPTOR paradict.npy to a sculptor .npz");
  cmd->footer(
      "Keeps the official vertex order (skull, then face), splits the skull into mandible and\n"
      "maxilla by the skinning weights and stores the trait/shape split of the coefficients.\n"
      "The file is read with a restricted unpickler that never executes code.\n\n"
      "Example:\n  sculptor import-official paradict.npy -o sculptor_official.npz");
  auto in = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  cmd->add_option("paradict", *in, "Official model file")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", *out, "Output .npz")->required();
  return [=] {
    const SculptorModel model = load_model(*in);
    save_model(*out, model);
    spdlog::info("import-official: {} vertices, {} shape + {} trait components -> {}",
                 model.num_vertices(), model.num_shape(), model.num_trait(), *out);
    return 0;
  };
}

}  // namespace sculptor::cli
