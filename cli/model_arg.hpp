#pragma once
// The --model argument of every subcommand: a file, or empty for the built-in default model.
#include <string>

#include "sculptor/model/model.hpp"

namespace sculptor::cli {

inline constexpr const char* kModelHelp =
    "Model file (.npz, or official paradict.npy); default: the built-in model (builtin); builtin:real: the "
    "built-in model learned on the real-anatomy templates (needs ../shared/data or the fetched ict-facekit and "
    "artisynth assets; docs/templates.md); official: the official model fetched by `sculptor assets fetch "
    "official` (docs/assets.md)";

SculptorModel load_model_or_default(const std::string& path);
// "official" -> the fetched paradict.npy (InvalidArgument saying how to fetch it when absent);
// anything else unchanged.
std::string resolve_model_path(const std::string& path);

}  // namespace sculptor::cli
