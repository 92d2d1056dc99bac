// The experiments of the model evaluation (experiments.hpp).
#include "sculptor/eval/experiments.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "sculptor/learning/learn.hpp"
#include "sculptor/model/fit.hpp"

namespace sculptor::eval {
using learning::RegisteredDataset;
namespace {

// Coordinates of one part cut out of a flattened joint vertex array.
Eigen::VectorXd part_coords(const Eigen::VectorXd& x, const ModelPart& p) {
  return x.segment(3 * p.first_vertex, 3 * p.num_vertices);
}
Eigen::VectorXd parts_coords(const Eigen::VectorXd& x, const SculptorModel& m,
                             const std::vector<std::string>& names) {
  const std::vector<Eigen::Index> rows = part_rows(m, names);
  Eigen::VectorXd out(static_cast<Eigen::Index>(rows.size()));
  for (std::size_t i = 0; i < rows.size(); ++i) out(static_cast<Eigen::Index>(i)) = x(rows[i]);
  return out;
}
Eigen::MatrixX3d as_points(const Eigen::VectorXd& x) {
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(x.data(), x.size() / 3, 3);
}
const ModelPart& part(const SculptorModel& m, const std::string& name) {
  return m.parts[static_cast<std::size_t>(m.find_part(name))];
}
Eigen::VectorXd scan(const RegisteredDataset& d, bool pre, int i) { return (pre ? d.pre : d.post).row(i).transpose(); }
const char* state(bool pre) { return pre ? "pre" : "post"; }

FitOptions fit_options(const std::vector<std::string>& parts, double lambda) {
  FitOptions fo;
  fo.parts = parts;
  fo.lambda_shape = fo.lambda_trait = lambda;
  return fo;
}

}  // namespace

nlohmann::json to_json(const MeanCi& c) { return {{"mean", c.mean}, {"ci95", c.half_width}, {"n", c.n}}; }

DatasetSplit split_dataset(const RegisteredDataset& data, int num_test) {
  const int n = data.num_subjects(), n_train = n - num_test;
  std::vector<int> train_rows, test_rows;
  for (int i = 0; i < n; ++i) (i < n_train ? train_rows : test_rows).push_back(i);
  return {data.subset(train_rows), data.subset(test_rows)};
}

SpaceCurvesResult space_curves_experiment(const RegisteredDataset& train, const CurveOptions& o) {
  spdlog::info("evaluate: curves (compactness, generalization, specificity)");
  return {space_curves(train.post, true, o), space_curves(train.post - train.pre, false, o)};
}

nlohmann::json to_json(const SpaceCurvesResult& r) {
  nlohmann::json j;
  for (const auto& [name, c] : {std::pair{"shape", &r.shape}, std::pair{"trait", &r.trait}})
    j[name] = {{"components", c->components}, {"compactness", c->compactness},
               {"generalization_rmse_mm", c->generalization_rmse_mm},
               {"specificity_rmse_mm", c->specificity_rmse_mm}};
  return j;
}

std::optional<AppearanceCompactness> appearance_compactness(const SculptorModel& model) {
  if (model.appearance_explained_variance.empty()) return std::nullopt;
  AppearanceCompactness r;
  double c = 0;
  for (std::size_t i = 0; i < model.appearance_explained_variance.size(); ++i) {
    c += model.appearance_explained_variance[i];
    r.components.push_back(static_cast<double>(i + 1));
    r.compactness.push_back(c);
  }
  r.source = model.appearance_source;
  return r;
}

nlohmann::json to_json(const AppearanceCompactness& r) {
  return {{"components", r.components}, {"compactness", r.compactness}, {"source", r.source}};
}

AblationModels learn_ablation_models(const RegisteredDataset& train) {
  spdlog::info("evaluate: learning SCULPTOR and SCULPTOR-SIMPLE from {} training subjects", train.num_subjects());
  learning::LearnOptions lo;
  lo.num_shape = -1;
  lo.num_trait = -1;
  lo.name = "sculptor (training split)";
  lo.learn_pose = false;  // the protocol fits identity only
  // As `sculptor learn` does: the training scans may be taken with the jaw slightly open or an
  // expression (synthetic:N takes 15 % so); unneutralised, the shape and trait spaces absorb it.
  lo.neutralise.enabled = true;
  AblationModels m{learning::learn_model(train, lo), {}};
  lo.variant = learning::ModelVariant::Simple;
  lo.name = "sculptor-simple (training split)";
  m.simple = learning::learn_model(train, lo);
  return m;
}

SkullFitting skull_fitting(const AblationModels& models, const RegisteredDataset& test, double lambda) {
  spdlog::info("evaluate: skull fitting on {} test subjects", test.num_subjects());
  const std::vector<std::string> skull{"mandible", "maxilla"};
  const FitOptions fo = fit_options(skull, lambda);
  auto fit_errors = [&](const SculptorModel& m, bool pre) {
    const LinearFitter fitter(m, fo);
    std::vector<double> errs;
    for (int i = 0; i < test.num_subjects(); ++i) {
      const Eigen::VectorXd y = scan(test, pre, i);
      const FitResult r = fitter.fit(y);
      errs.push_back(distance_stats(vertex_distances(parts_coords(r.vertices, m, skull), parts_coords(y, m, skull))).mean_mm);
    }
    return errs;
  };
  SkullFitting r;
  r.simple_components = models.simple.num_shape();
  r.sculptor_shape = models.sculptor.num_shape();
  r.sculptor_trait = models.sculptor.num_trait();
  for (const bool pre : {true, false}) {
    const std::vector<double> es = fit_errors(models.simple, pre), ef = fit_errors(models.sculptor, pre);
    std::vector<double> diff;
    for (std::size_t i = 0; i < es.size(); ++i) diff.push_back(es[i] - ef[i]);
    // Not `(pre ? r.pre : r.post) = {...}`: GCC 12 assigns that to r.pre either way.
    SkullFittingRow& row = pre ? r.pre : r.post;
    row = {mean_ci95(es), mean_ci95(ef), mean_ci95(diff)};
  }
  return r;
}

nlohmann::json to_json(const SkullFitting& r) {
  nlohmann::json j;
  for (const bool pre : {true, false}) {
    const SkullFittingRow& row = pre ? r.pre : r.post;
    j[state(pre)] = {{"simple_mean_mm", to_json(row.simple_mean_mm)}, {"sculptor_mean_mm", to_json(row.sculptor_mean_mm)},
                     {"simple_minus_sculptor_mm", to_json(row.simple_minus_sculptor_mm)},
                     {"simple_components", r.simple_components},
                     {"sculptor_components", r.sculptor_shape + r.sculptor_trait}};
  }
  return j;
}

FaceFitting face_fitting(const SculptorModel& full, const RegisteredDataset& test, double lambda,
                         const std::vector<int>& totals) {
  spdlog::info("evaluate: face fitting");
  FaceFitting r;
  for (int total : totals) {
    const int half = total / 2;
    if (total > full.num_shape() || total - half > full.num_trait() || half < 1) continue;
    for (const bool pre : {true, false}) {
      FitOptions so = fit_options({"face"}, lambda), st = so;
      so.num_shape = total;
      so.num_trait = 0;
      st.num_shape = half;
      st.num_trait = total - half;
      auto rmse = [&](const FitOptions& fo) {
        const LinearFitter fitter(full, fo);
        std::vector<double> e;
        for (int i = 0; i < test.num_subjects(); ++i) {
          const Eigen::VectorXd y = scan(test, pre, i);
          e.push_back(distance_stats(vertex_distances(parts_coords(fitter.fit(y).vertices, full, {"face"}),
                                                   parts_coords(y, full, {"face"}))).rms_mm);
        }
        return mean_ci95(e);
      };
      r.rows.push_back({total, pre, half, total - half, rmse(so), rmse(st)});
    }
  }
  return r;
}

nlohmann::json to_json(const FaceFitting& r) {
  nlohmann::json j = nlohmann::json::object();
  for (const FaceFittingRow& row : r.rows)
    j[fmt::format("total_{}", row.total)][state(row.pre)] = {{"shape_only_rmse_mm", to_json(row.shape_only_rmse_mm)},
                                                             {"shape_trait_rmse_mm", to_json(row.shape_trait_rmse_mm)}};
  return j;
}

Completion completion(const SculptorModel& full, const RegisteredDataset& test, double lambda) {
  spdlog::info("evaluate: skull completion");
  Completion r;
  for (const auto& [missing, observed] :
       {std::pair<std::string, std::vector<std::string>>{"maxilla", {"mandible", "face"}},
        std::pair<std::string, std::vector<std::string>>{"mandible", {"maxilla", "face"}}}) {
    const LinearFitter fitter(full, fit_options(observed, lambda));
    const ModelPart& mp = part(full, missing);
    for (const bool pre : {true, false}) {
      std::vector<double> haus, mean;
      for (int i = 0; i < test.num_subjects(); ++i) {
        const Eigen::VectorXd y = scan(test, pre, i);
        const Eigen::VectorXd pred = part_coords(fitter.fit(y).vertices, mp), truth = part_coords(y, mp);
        haus.push_back(chamfer_hausdorff(as_points(pred), as_points(truth)).hausdorff_mm);
        mean.push_back(distance_stats(vertex_distances(pred, truth)).mean_mm);
      }
      r.rows.push_back({missing, pre, mean_ci95(haus), mean_ci95(mean)});
    }
  }
  return r;
}

nlohmann::json to_json(const Completion& r) {
  nlohmann::json j = nlohmann::json::object();
  for (const CompletionRow& row : r.rows)
    j[row.missing][state(row.pre)] = {{"hausdorff_mm", to_json(row.hausdorff_mm)},
                                      {"mean_vertex_error_mm", to_json(row.mean_vertex_error_mm)}};
  return j;
}

std::optional<PoseFitting> pose_fitting(const RegisteredDataset& train, const RegisteredDataset& test, double lambda) {
  if (test.posed.empty()) return std::nullopt;
  spdlog::info("evaluate: fitting with pose, {} jaw-open test scans", test.posed.size());
  // W and P learned from the training split's jaw-open scans (the identity tables fit neutral
  // scans, where W and P play no part).
  learning::LearnOptions lp;
  lp.num_shape = -1;
  lp.num_trait = -1;
  lp.name = "sculptor with W, P (training split)";
  lp.neutralise.enabled = true;
  const SculptorModel pm = learning::learn_model(train, lp);
  const FitOptions fo = fit_options({"face"}, lambda);
  const LinearFitter closed(pm, fo);
  const PoseFitter posed(pm, fo);
  const ModelPart& face = part(pm, "face");
  const ModelPart& mand = part(pm, "mandible");
  std::vector<double> face0, face1, mand0, mand1, opening;
  for (const learning::PosedScan& s : test.posed) {
    const Eigen::VectorXd& y = s.vertices;
    const Eigen::VectorXd a = closed.fit(y).vertices;
    const PoseFitResult b = posed.fit(y);
    face0.push_back(distance_stats(vertex_distances(part_coords(a, face), part_coords(y, face))).rms_mm);
    face1.push_back(distance_stats(vertex_distances(part_coords(b.vertices, face), part_coords(y, face))).rms_mm);
    mand0.push_back(distance_stats(vertex_distances(part_coords(a, mand), part_coords(y, mand))).mean_mm);
    mand1.push_back(distance_stats(vertex_distances(part_coords(b.vertices, mand), part_coords(y, mand))).mean_mm);
    if (s.truth.contains("opening_deg"))
      opening.push_back(b.jaw_rot.norm() * 180.0 / 3.14159265358979323846 - std::abs(s.truth["opening_deg"].get<double>()));
  }
  PoseFitting r;
  r.scans = test.posed.size();
  r.pose_space_learned = pm.posedirs_learned;
  r.face_rmse_without_pose_mm = mean_ci95(face0);
  r.mandible_mean_without_pose_mm = mean_ci95(mand0);
  r.face_rmse_with_pose_mm = mean_ci95(face1);
  r.mandible_mean_with_pose_mm = mean_ci95(mand1);
  if (opening.size() >= 2) r.opening_error_deg = mean_ci95(opening);
  return r;
}

nlohmann::json to_json(const PoseFitting& r) {
  nlohmann::json j = {{"scans", r.scans},
                      {"pose_space_learned", r.pose_space_learned},
                      {"without_pose", {{"face_rmse_mm", to_json(r.face_rmse_without_pose_mm)},
                                        {"mandible_mean_mm", to_json(r.mandible_mean_without_pose_mm)}}},
                      {"with_pose", {{"face_rmse_mm", to_json(r.face_rmse_with_pose_mm)},
                                     {"mandible_mean_mm", to_json(r.mandible_mean_with_pose_mm)}}}};
  if (r.opening_error_deg) j["opening_error_deg"] = to_json(*r.opening_error_deg);
  return j;
}

std::optional<TraitCorrelation> trait_correlation(const SculptorModel& model, const SculptorModel& fallback,
                                                  const RegisteredDataset& data) {
  TraitCorrelation r;
  r.evaluated_model = model.num_vertices() == data.num_vertices() && model.num_trait() > 0;
  const SculptorModel& tm = r.evaluated_model ? model : fallback;
  const int kt = std::min(tm.num_trait(), 5);
  if (kt <= 0) return std::nullopt;
  const int n = data.num_subjects();
  r.subjects = n;
  r.planned = std::any_of(data.plans.begin(), data.plans.end(), [](const nlohmann::json& p) { return !p.empty(); });
  if (!r.planned) return r;
  const Eigen::MatrixXd Dk = tm.traitdirs.leftCols(kt).cast<double>();
  const Eigen::LDLT<Eigen::MatrixXd> proj(Dk.transpose() * Dk);
  std::vector<std::vector<double>> coeff(static_cast<std::size_t>(kt));
  std::vector<std::vector<double>> plan(kPlanFields.size());
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd d = (data.post.row(i) - data.pre.row(i)).transpose();
    const Eigen::VectorXd g = proj.solve(Dk.transpose() * d);
    for (int k = 0; k < kt; ++k) coeff[static_cast<std::size_t>(k)].push_back(g(k));
    for (std::size_t f = 0; f < kPlanFields.size(); ++f)
      plan[f].push_back(data.plans[static_cast<std::size_t>(i)].value(kPlanFields[f], 0.0));
  }
  for (int k = 0; k < kt; ++k) {
    std::array<double, kPlanFields.size()> row{};
    for (std::size_t f = 0; f < kPlanFields.size(); ++f) row[f] = pearson_correlation(coeff[static_cast<std::size_t>(k)], plan[f]);
    r.correlation.push_back(row);
  }
  return r;
}

nlohmann::json to_json(const TraitCorrelation& r) {
  if (!r.planned) return "no surgery plans in the dataset";
  nlohmann::json j = nlohmann::json::object();
  for (std::size_t k = 0; k < r.correlation.size(); ++k)
    for (std::size_t f = 0; f < kPlanFields.size(); ++f)
      j[fmt::format("component_{}", k + 1)][kPlanFields[f]] = r.correlation[k][f];
  return j;
}

}  // namespace sculptor::eval
