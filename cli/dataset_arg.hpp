#pragma once
// The DATASET argument of `learn` and `evaluate-model`: a folder written by
// `sculptor synth population` (or any registered data in that layout), or
// `synthetic:N[:coarse][:SEED][:nonneutral=F][:jawopen=F]` for the same virtual LUCY generated in
// memory.
#include <string>

#include "sculptor/learning/dataset.hpp"

namespace sculptor::cli {

inline constexpr const char* kDatasetHelp =
    "Registered dataset: a folder of subject_NNN/{pre,post}/ meshes (sculptor synth population), "
    "or synthetic:N[:coarse][:SEED][:nonneutral=F][:jawopen=F] to generate N virtual LUCY subjects in memory "
    "(nonneutral: the share of subjects with a non-neutral pre- or post-op scan, default 0.15; "
    "jawopen: the share with a jaw-open scan, default 0.25)";

learning::RegisteredDataset load_dataset_arg(const std::string& arg);

}  // namespace sculptor::cli
