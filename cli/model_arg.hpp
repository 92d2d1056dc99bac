#pragma once
// The --model argument of every subcommand: a file, or empty for the built-in default model.
#include <string>

#include "sculptor/model/model.hpp"

namespace sculptor::cli {

inline constexpr const char* kModelHelp =
    "Model file (.npz, or official paradict.npy); default: the built-in model (builtin); builtin:real: the "
    "built-in model learned on the real-anatomy templates (needs ../shared/data; docs/templates.md)";

SculptorModel load_model_or_default(const std::string& path);

}  // namespace sculptor::cli
