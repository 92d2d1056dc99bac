#pragma once
// Each subcommand registers itself on the app and returns the callback that runs it.
#include <CLI/CLI.hpp>
#include <functional>

namespace sculptor::cli {

using Run = std::function<int()>;

Run add_info(CLI::App& app);
Run add_forward(CLI::App& app);
Run add_convert(CLI::App& app);
Run add_import_official(CLI::App& app);
Run add_bench(CLI::App& app);
Run add_render(CLI::App& app);
Run add_synth(CLI::App& app);
Run add_generate(CLI::App& app);
Run add_learn(CLI::App& app);
Run add_evaluate(CLI::App& app);
Run add_ct(CLI::App& app);
Run add_register(CLI::App& app);
Run add_fit(CLI::App& app);

}  // namespace sculptor::cli
