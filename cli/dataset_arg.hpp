#pragma once
// The DATASET argument of `learn` and `evaluate-model`: a folder written by
// `sculptor synth population` (or any registered data in that layout), or
// `synthetic:N[:coarse|:real][:SEED][:nonneutral=F][:jawopen=F]` for the same virtual LUCY generated in
// memory (:real: on the real-anatomy templates built from ../shared/data).
#include <string>

#include "sculptor/learning/dataset.hpp"

namespace sculptor::cli {

inline constexpr const char* kDatasetHelp =
    "Registered dataset: a folder of subject_NNN/{pre,post}/ meshes (sculptor synth population), "
    "or synthetic:N[:coarse|:real][:SEED][:nonneutral=F][:jawopen=F] to generate N virtual LUCY subjects in memory "
    "(real: on the real-anatomy templates, ICT-FaceKit skin and ArtiSynth bones from ../shared/data; nonneutral: the share of subjects with a non-neutral pre- or post-op scan, default 0.15; "
    "jawopen: the share with a jaw-open scan, default 0.25)";

learning::RegisteredDataset load_dataset_arg(const std::string& arg);

// The real-anatomy templates (cached), or InvalidArgument naming `what` and where the data is
// looked for when it is absent.
std::shared_ptr<const anatomy::RealTemplates> real_templates_or_throw(const std::string& what);

}  // namespace sculptor::cli
