#pragma once
// The experiments of the paper's "Model Evaluation" (report.hpp, `sculptor evaluate-model`),
// each a function returning plain data, with to_json giving its part of report.json.
// evaluate_model runs them on the training / test split and writes the report from the results:
//
//   const DatasetSplit s = split_dataset(data, 12);
//   const AblationModels m = learn_ablation_models(s.train);
//   const SkullFitting skull = skull_fitting(m, s.test, 0.08);   // SIMPLE vs SCULPTOR
//   nlohmann::json j = to_json(skull);
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "sculptor/eval/curves.hpp"
#include "sculptor/eval/metrics.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor::eval {

// {"mean", "ci95" (the half-width), "n"}.
nlohmann::json to_json(const MeanCi& c);

// The first N - num_test subjects train, the last num_test test.
struct DatasetSplit {
  learning::RegisteredDataset train, test;
};
DatasetSplit split_dataset(const learning::RegisteredDataset& data, int num_test);

// Compactness, generalization and specificity of the shape space (post-op scans, centred) and
// of the trait space (d = post - pre, about "no change") of the training split (curves.hpp).
struct SpaceCurvesResult {
  SpaceCurves shape, trait;
};
SpaceCurvesResult space_curves_experiment(const learning::RegisteredDataset& train,
                                          const CurveOptions& options);
nlohmann::json to_json(const SpaceCurvesResult& r);  // {"shape": ..., "trait": ...}

// The model's own stored explained-variance fractions, cumulated (the dataset holds geometry
// only; the appearance PCA was learned from textures, learning/appearance.hpp). nullopt when the
// model stores none.
struct AppearanceCompactness {
  std::vector<double> components, compactness;  // k = 1..K, cumulative fraction
  std::string source;
};
std::optional<AppearanceCompactness> appearance_compactness(const SculptorModel& model);
nlohmann::json to_json(const AppearanceCompactness& r);

// The ablations learned from the training split (every component, identity only, training scans
// neutralised as `sculptor learn` does): SCULPTOR (shape + trait) and SCULPTOR-SIMPLE (all pre
// and post scans as shape).
struct AblationModels {
  SculptorModel sculptor, simple;
};
AblationModels learn_ablation_models(const learning::RegisteredDataset& train);

// Skull fitting on the test scans (mandible and maxilla observed and evaluated), SIMPLE vs
// SCULPTOR at equal component totals: mean per-vertex error (the paper's "MSE", mm) over the
// test subjects, and the paired difference.
struct SkullFittingRow {
  MeanCi simple_mean_mm, sculptor_mean_mm, simple_minus_sculptor_mm;
};
struct SkullFitting {
  SkullFittingRow pre, post;
  int simple_components = 0;  // shape
  int sculptor_shape = 0, sculptor_trait = 0;
};
SkullFitting skull_fitting(const AblationModels& models, const learning::RegisteredDataset& test,
                           double lambda);
nlohmann::json to_json(const SkullFitting& r);  // {"pre": ..., "post": ...}

// Face RMSE on the test scans, SCULPTOR with shape only vs shape + trait at each total the model
// allows (half shape, the rest trait).
struct FaceFittingRow {
  int total = 0;
  bool pre = true;
  int shape = 0, trait = 0;  // the shape + trait split of the total
  MeanCi shape_only_rmse_mm, shape_trait_rmse_mm;
};
struct FaceFitting {
  std::vector<FaceFittingRow> rows;  // by total, pre then post
};
FaceFitting face_fitting(const SculptorModel& sculptor, const learning::RegisteredDataset& test,
                         double lambda, const std::vector<int>& totals);
nlohmann::json to_json(const FaceFitting& r);  // {"total_<n>": {"pre": ..., "post": ...}}

// A missing bone predicted by SCULPTOR from the other bone and the face: Hausdorff distance and
// mean per-vertex error to the test scans' bone.
struct CompletionRow {
  std::string missing;
  bool pre = true;
  MeanCi hausdorff_mm, mean_vertex_error_mm;
};
struct Completion {
  std::vector<CompletionRow> rows;  // maxilla then mandible, pre then post
};
Completion completion(const SculptorModel& sculptor, const learning::RegisteredDataset& test,
                      double lambda);
nlohmann::json to_json(const Completion& r);  // {"<missing>": {"pre": ..., "post": ...}}

// The test split's jaw-open scans (face observed, skull predicted) fitted by SCULPTOR with W and
// P learned from the training split's jaw-open scans, without and with the jaw pose. nullopt
// when the test split has no jaw-open scans.
struct PoseFitting {
  std::size_t scans = 0;
  bool pose_space_learned = false;
  MeanCi face_rmse_without_pose_mm, mandible_mean_without_pose_mm;
  MeanCi face_rmse_with_pose_mm, mandible_mean_with_pose_mm;
  std::optional<MeanCi> opening_error_deg;  // fitted jaw rotation - the generator's opening
};
std::optional<PoseFitting> pose_fitting(const learning::RegisteredDataset& train,
                                        const learning::RegisteredDataset& test, double lambda);
nlohmann::json to_json(const PoseFitting& r);

inline constexpr std::array<const char*, 4> kPlanFields{"bsso_mm", "lefort_advance_mm",
                                                        "lefort_impaction_mm", "genioplasty_mm"};

// Pearson correlation over all subjects of each leading trait coefficient (at most 5) of
// d = post - pre (least-squares projection on the trait basis) with the surgery plans' fields
// (kPlanFields). The basis is the evaluated model's when it fits the dataset (same vertices, a
// trait space), else `fallback`'s (the training-split model). nullopt when that model has no
// trait components; `planned` false (no correlations) when no subject has a plan.
struct TraitCorrelation {
  bool planned = false;
  bool evaluated_model = true;  // the basis is the evaluated model's (else the fallback's)
  int subjects = 0;
  std::vector<std::array<double, kPlanFields.size()>> correlation;  // per component, per field
};
std::optional<TraitCorrelation> trait_correlation(const SculptorModel& model,
                                                  const SculptorModel& fallback,
                                                  const learning::RegisteredDataset& data);
// {"component_<k>": {"<field>": r}}, or the string "no surgery plans in the dataset".
nlohmann::json to_json(const TraitCorrelation& r);

}  // namespace sculptor::eval
