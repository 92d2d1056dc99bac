#pragma once
// `sculptor evaluate-model`: the paper's "Model Evaluation" on a registered dataset with a
// held-out test split, written as REPORT_DIR/index.html with report.json, CSV tables, PNG and
// SVG plots and renders.
//
//   curves     compactness, generalization, specificity of the shape and trait spaces
//              learned from the training split (eval/curves.hpp);
//   skull      fitting error on the test scans' skulls: SCULPTOR-SIMPLE (all pre + post scans
//              as shape, 2N - 1 components) vs SCULPTOR (N - 1 shape + N trait), pre and post;
//   face       face RMSE: shape-only vs shape + trait models with equal component totals;
//   completion fit the other parts, predict a missing maxilla or mandible (Hausdorff);
//   traits     correlation of trait coefficients with the surgery plans, and renders of the
//              leading trait components at +-2 sd.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "sculptor/eval/curves.hpp"
#include "sculptor/learning/dataset.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor::eval {

struct EvaluationOptions {
  int num_test = 12;  // paper: 72 training + 12 test pairs; the last subjects are the test split
  double lambda = 0.08;                 // lambda_b = lambda_g of the fitting energy (paper)
  std::vector<int> face_totals{10, 20, 40};  // component totals of the shape-only vs shape + trait face table
  int num_trait_renders = 3;            // leading trait components rendered at +-2 sd
  int render_size = 320;                // pixels per view
  CurveOptions curves{};
  void validate(int num_subjects) const;
};

// Runs everything, writes the report into `out_dir` (created; files written atomically) and
// returns report.json's content. Every number in it is finite (checked before writing).
nlohmann::json evaluate_model(const SculptorModel& model, const learning::RegisteredDataset& data,
                              const std::filesystem::path& out_dir,
                              const EvaluationOptions& options = {});

}  // namespace sculptor::eval
