#pragma once
// The DATASET argument of `learn` and `evaluate-model`: a folder written by
// `sculptor synth population` (or any registered data in that layout), or
// `synthetic:N[:coarse][:SEED]` for the same virtual LUCY generated in memory.
#include <string>

#include "sculptor/learning/dataset.hpp"

namespace sculptor::cli {

inline constexpr const char* kDatasetHelp =
    "Registered dataset: a folder of subject_NNN/{pre,post}/ meshes (sculptor synth population), "
    "or synthetic:N[:coarse][:SEED] to generate N virtual LUCY subjects in memory";

learning::RegisteredDataset load_dataset_arg(const std::string& arg);

}  // namespace sculptor::cli
