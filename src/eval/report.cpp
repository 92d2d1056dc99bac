// `sculptor evaluate-model`: the experiments (experiments.hpp) run on the split and written as
// report.json, an HTML page, CSV tables, plots and renders.
#include "sculptor/eval/report.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/progress.hpp"
#include "sculptor/eval/experiments.hpp"
#include "sculptor/eval/plot.hpp"
#include "sculptor/model/mesh_export.hpp"
#include "sculptor/render/contact_sheet.hpp"
#include "sculptor/render/render.hpp"

namespace sculptor::eval {
namespace fs = std::filesystem;
using learning::RegisteredDataset;
namespace {

std::string ci_text(const MeanCi& c) { return fmt::format("{:.3f} &plusmn; {:.3f}", c.mean, c.half_width); }
const char* state(bool pre) { return pre ? "pre" : "post"; }

struct Html {
  std::string body;
  void h2(const std::string& t) { body += "<h2>" + t + "</h2>\n"; }
  void p(const std::string& t) { body += "<p>" + t + "</p>\n"; }
  void table(const std::vector<std::string>& head, const std::vector<std::vector<std::string>>& rows) {
    body += "<table><tr>";
    for (const auto& h : head) body += "<th>" + h + "</th>";
    body += "</tr>\n";
    for (const auto& r : rows) {
      body += "<tr>";
      for (const auto& c : r) body += "<td>" + c + "</td>";
      body += "</tr>\n";
    }
    body += "</table>\n";
  }
  void img(const std::string& file, const std::string& alt) {
    body += fmt::format("<figure><img src=\"{0}\" alt=\"{1}\"><figcaption>{1}</figcaption></figure>\n", file, alt);
  }
};

void write_csv(const fs::path& path, const std::vector<std::string>& head,
               const std::vector<std::vector<double>>& cols) {
  std::string s;
  for (std::size_t c = 0; c < head.size(); ++c) s += (c ? "," : "") + head[c];
  s += "\n";
  for (std::size_t r = 0; r < cols[0].size(); ++r) {
    for (std::size_t c = 0; c < cols.size(); ++c) s += fmt::format("{}{:.6g}", c ? "," : "", cols[c][r]);
    s += "\n";
  }
  write_bytes_atomic(path, s);
}

void write_plot(const fs::path& dir, const std::string& stem, const Plot& plot) {
  write_bytes_atomic(dir / (stem + ".svg"), plot_svg(plot));
  write_png(dir / (stem + ".png"), plot_image(plot));
}

// Every number in a JSON tree is finite (the report promises it).
void check_finite(const nlohmann::json& j, const std::string& where) {
  if (j.is_number_float())
    SCULPTOR_CHECK(std::isfinite(j.get<double>()), NumericalError, "evaluate_model: {} is not finite", where);
  if (j.is_object())
    for (auto it = j.begin(); it != j.end(); ++it) check_finite(it.value(), where + "." + it.key());
  if (j.is_array())
    for (std::size_t i = 0; i < j.size(); ++i) check_finite(j[i], fmt::format("{}[{}]", where, i));
}

// Head at vertices x: skull opaque, face translucent over it.
Image render_head(const SculptorModel& m, const Eigen::VectorXd& x, View view, int size) {
  const Eigen::VectorXf xf = x.cast<float>();
  const std::vector<TriMesh> meshes = part_meshes(m, xf.data());
  std::vector<RenderItem> items;
  for (std::size_t p = 0; p < meshes.size(); ++p) {
    RenderItem it;
    it.mesh = meshes[p];
    it.name = m.parts[p].name;
    const bool face = m.parts[p].name == "face";
    it.color = face ? kSkinColor : kBoneColor;
    it.opacity = face ? 0.35 : 1.0;
    items.push_back(std::move(it));
  }
  RenderOptions ro;
  ro.width = ro.height = size;
  ro.view = view;
  return render(items, ro);
}

std::vector<double> as_double(const std::vector<int>& v) { return std::vector<double>(v.begin(), v.end()); }

// The three curve plots (shape and trait spaces in each) and a CSV per space.
void write_curves(const fs::path& out, const SpaceCurvesResult& r, Html& html) {
  html.h2("Compactness, generalization, specificity (training split)");
  struct CurveKind {
    const char* stem;
    const char* title;
    const char* ylabel;
    std::function<std::vector<double>(const SpaceCurves&)> y, band;
  };
  const std::vector<CurveKind> kinds{
      {"compactness", "Compactness", "explained variance (fraction)",
       [](const SpaceCurves& c) { return c.compactness; }, nullptr},
      {"generalization", "Generalization (leave-one-out)", "RMS per-vertex error (mm)",
       [](const SpaceCurves& c) { return c.generalization_rmse_mm; },
       [](const SpaceCurves& c) { return c.generalization_sd_mm; }},
      {"specificity", "Specificity", "RMS distance to nearest training scan (mm)",
       [](const SpaceCurves& c) { return c.specificity_rmse_mm; },
       [](const SpaceCurves& c) { return c.specificity_sd_mm; }}};
  for (const CurveKind& k : kinds) {
    Plot plot;
    plot.title = k.title;
    plot.x_label = "number of components";
    plot.y_label = k.ylabel;
    int s = 0;
    for (const auto& [name, c] : {std::pair{"shape (post-op)", &r.shape}, std::pair{"trait (post - pre)", &r.trait}}) {
      PlotSeries ser;
      ser.name = name;
      ser.x = as_double(c->components);
      ser.y = k.y(*c);
      if (k.band) ser.band = k.band(*c);
      ser.color = series_color(s++);
      plot.series.push_back(ser);
    }
    write_plot(out, k.stem, plot);
    html.img(std::string(k.stem) + ".png", std::string(k.title) + " (SVG: " + k.stem + ".svg)");
  }
  for (const auto& [name, c] : {std::pair{"shape", &r.shape}, std::pair{"trait", &r.trait}})
    write_csv(out / fmt::format("curves_{}.csv", name),
              {"components", "compactness", "generalization_rmse_mm", "generalization_sd_mm",
               "specificity_rmse_mm", "specificity_sd_mm"},
              {as_double(c->components), c->compactness, c->generalization_rmse_mm,
               c->generalization_sd_mm, c->specificity_rmse_mm, c->specificity_sd_mm});
}

void write_appearance(const fs::path& out, const SculptorModel& model, const std::optional<AppearanceCompactness>& r,
                      Html& html) {
  if (!r) {
    html.p("Appearance: the model stores no appearance explained variance (no texture PCA).");
    return;
  }
  Plot plot;
  plot.title = "Appearance compactness";
  plot.x_label = "number of components";
  plot.y_label = "explained variance (fraction)";
  PlotSeries ser;
  ser.name = "appearance (texture PCA)";
  ser.x = r->components;
  ser.y = r->compactness;
  ser.color = series_color(2);
  plot.series.push_back(ser);
  write_plot(out, "compactness_appearance", plot);
  write_csv(out / "curves_appearance.csv", {"components", "compactness"}, {r->components, r->compactness});
  html.p(fmt::format("Appearance: {} components of a {}x{} texture PCA explain {:.1f} % of the "
                     "training variance ({}).",
                     model.num_appearance(), model.tex_width, model.tex_height, 100.0 * r->compactness.back(),
                     r->source));
  html.img("compactness_appearance.png", "Appearance compactness (SVG: compactness_appearance.svg)");
}

void write_skull_fitting(const SkullFitting& r, Html& html) {
  html.h2("Skull fitting (test split)");
  std::vector<std::vector<std::string>> rows;
  for (const bool pre : {true, false}) {
    const SkullFittingRow& row = pre ? r.pre : r.post;
    rows.push_back({state(pre), fmt::format("{} shape", r.simple_components), ci_text(row.simple_mean_mm),
                    fmt::format("{} shape + {} trait", r.sculptor_shape, r.sculptor_trait), ci_text(row.sculptor_mean_mm),
                    ci_text(row.simple_minus_sculptor_mm)});
  }
  html.table({"scans", "SIMPLE components", "SIMPLE error (mm)", "SCULPTOR components",
              "SCULPTOR error (mm)", "SIMPLE - SCULPTOR (mm, paired)"},
             rows);
  html.p("Error: mean per-vertex distance over the mandible and maxilla (the paper's tables call it "
         "MSE, in mm), mean &plusmn; 95 % confidence half-width over the test subjects. The paper "
         "reports 2.01/2.04 (SIMPLE) vs 1.77/1.77 mm (SCULPTOR), pre/post, on LUCY.");
}

void write_face_fitting(const FaceFitting& r, Html& html) {
  html.h2("Face fitting (test split)");
  std::vector<std::vector<std::string>> rows;
  for (const FaceFittingRow& row : r.rows)
    rows.push_back({std::to_string(row.total), state(row.pre), ci_text(row.shape_only_rmse_mm),
                    fmt::format("{} + {}", row.shape, row.trait), ci_text(row.shape_trait_rmse_mm)});
  html.table({"components", "scans", "shape only: face RMSE (mm)", "shape + trait", "shape + trait: face RMSE (mm)"},
             rows);
}

void write_completion(const Completion& r, Html& html) {
  html.h2("Completion of a missing bone (test split, SCULPTOR)");
  std::vector<std::vector<std::string>> rows;
  for (const CompletionRow& row : r.rows)
    rows.push_back({row.missing, state(row.pre), ci_text(row.hausdorff_mm), ci_text(row.mean_vertex_error_mm)});
  html.table({"missing", "scans", "Hausdorff (mm)", "mean per-vertex error (mm)"}, rows);
  html.p("Paper (SCULPTOR-2, LUCY): missing maxilla 2.149/2.156 mm, missing mandible 2.259/2.193 mm "
         "Hausdorff, pre/post.");
}

void write_pose_fitting(const PoseFitting& r, double lambda, Html& html) {
  html.h2("Fitting with pose (test split, jaw-open scans, SCULPTOR)");
  html.table({"fit", "face RMSE (mm, fitted)", "mandible mean error (mm, predicted)"},
             {{"beta, gamma (theta = 0)", ci_text(r.face_rmse_without_pose_mm), ci_text(r.mandible_mean_without_pose_mm)},
              {"beta, gamma, jaw theta", ci_text(r.face_rmse_with_pose_mm), ci_text(r.mandible_mean_with_pose_mm)}});
  html.p(fmt::format(
      "{} jaw-open scans of the test subjects, the face fitted (lambda {}), the skull predicted, "
      "by SCULPTOR with W and P learned from the training split's jaw-open scans ({}). With "
      "pose: the jaw rotation about the condyle midpoint and its translation are fitted with "
      "beta and gamma (model/fit.hpp, PoseFitter).{}",
      r.scans, lambda, r.pose_space_learned ? "learned" : "none there: rule W, P = 0",
      r.opening_error_deg
          ? fmt::format(" Fitted jaw rotation minus the generator's opening: {} deg.", ci_text(*r.opening_error_deg))
          : std::string()));
}

void write_trait_correlation(const std::optional<TraitCorrelation>& r, Html& html) {
  html.h2("What the trait components mean");
  if (!r) return;
  if (!r->planned) {
    html.p("The dataset has no surgery plans (no subject has a plan.json): no correlation of the trait "
           "components with what was done.");
    return;
  }
  std::vector<std::vector<std::string>> rows;
  for (std::size_t k = 0; k < r->correlation.size(); ++k) {
    std::vector<std::string> row{std::to_string(k + 1)};
    for (const double c : r->correlation[k]) row.push_back(fmt::format("{:+.2f}", c));
    rows.push_back(row);
  }
  std::vector<std::string> head{"trait component"};
  for (const char* f : kPlanFields) head.emplace_back(f);
  html.p(fmt::format("Pearson correlation over all {} subjects of each trait coefficient of d = post - pre "
                     "(least-squares projection on {}'s trait basis) with the surgery plan.",
                     r->subjects, r->evaluated_model ? "the evaluated model" : "the training-split model"));
  html.table(head, rows);
}

// The evaluated model's leading trait components at +-2 sd, one contact sheet each.
void write_trait_renders(const fs::path& out, const SculptorModel& model, const EvaluationOptions& o, Html& html) {
  const int nr = std::min(o.num_trait_renders, model.num_trait());
  if (nr > 0) spdlog::info("evaluate: rendering {} trait components", nr);
  const Eigen::VectorXd T = Eigen::Map<const Eigen::VectorXf>(model.v_template.data(), 3 * model.num_vertices()).cast<double>();
  for (int k = 0; k < nr; ++k) {
    std::vector<Image> cells;
    std::vector<std::string> labels;
    for (const double s : {-2.0, 2.0})
      for (const View v : {View::ThreeQuarter, View::Side}) {
        cells.push_back(render_head(model, T + s * model.traitdirs.col(k).cast<double>(), v, o.render_size));
        labels.push_back(fmt::format("trait {} {:+.0f} sd, {}", k + 1, s, to_string(v)));
      }
    ContactSheetOptions cs;
    cs.columns = 4;
    cs.labels = labels;
    cs.title = fmt::format("{}: trait component {} at -2 and +2 sd", model.name, k + 1);
    const std::string file = fmt::format("trait_{}.png", k + 1);
    write_png(out / file, contact_sheet(cells, cs));
    html.img(file, fmt::format("trait component {} at -2 sd (left pair) and +2 sd (right pair)", k + 1));
  }
}

}  // namespace

void EvaluationOptions::validate(int num_subjects) const {
  SCULPTOR_CHECK(num_test >= 2 && num_subjects - num_test >= 4, InvalidArgument,
                 "evaluate-model: {} subjects cannot give {} test subjects (>= 2) and >= 4 training subjects",
                 num_subjects, num_test);
  SCULPTOR_CHECK(lambda >= 0, InvalidArgument, "EvaluationOptions.lambda is {}, expected >= 0", lambda);
  SCULPTOR_CHECK(render_size >= 64, InvalidArgument, "EvaluationOptions.render_size is {}, expected >= 64",
                 render_size);
  SCULPTOR_CHECK(num_trait_renders >= 0, InvalidArgument,
                 "EvaluationOptions.num_trait_renders is {}, expected >= 0", num_trait_renders);
  curves.validate();
}

nlohmann::json evaluate_model(const SculptorModel& model, const RegisteredDataset& data,
                              const fs::path& out, const EvaluationOptions& o) {
  o.validate(data.num_subjects());
  const auto t_start = std::chrono::steady_clock::now();
  std::error_code ec;
  fs::create_directories(out, ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create the report folder: {}", out.string(), ec.message());

  const int N = data.num_subjects(), n_test = o.num_test, n_train = N - n_test;
  const DatasetSplit split = split_dataset(data, n_test);
  nlohmann::json J;
  Html html;
  J["dataset"] = {{"subjects", N}, {"train", n_train}, {"test", n_test}, {"vertices", data.num_vertices()}};
  J["model"] = {{"name", model.name}, {"provenance", model.provenance}, {"vertices", model.num_vertices()},
                {"shape", model.num_shape()}, {"trait", model.num_trait()}};
  html.p(fmt::format("Model <b>{}</b> ({} vertices, {} shape + {} trait components): {}", model.name,
                     model.num_vertices(), model.num_shape(), model.num_trait(), model.provenance));
  html.p(fmt::format("Dataset: {} subjects with pre- and post-operative scans; training split {} (the "
                     "first), test split {} (the last). Fitting energy: mean squared per-vertex "
                     "distance + &lambda; (|&beta;|&sup2; + |&gamma;|&sup2;), &lambda; = {} (paper).",
                     N, n_train, n_test, o.lambda));

  // The experiments, one progress step each (the curves and the skull fits take most of the time).
  ProgressTask progress("evaluate-model", 8);
  const SpaceCurvesResult curves = space_curves_experiment(split.train, o.curves);
  progress.advance();
  J["curves"] = to_json(curves);
  write_curves(out, curves, html);
  const std::optional<AppearanceCompactness> appearance = appearance_compactness(model);
  if (appearance) J["curves"]["appearance"] = to_json(*appearance);
  write_appearance(out, model, appearance, html);
  progress.advance();

  const AblationModels models = learn_ablation_models(split.train);
  progress.advance();
  const SkullFitting skull = skull_fitting(models, split.test, o.lambda);
  J["skull_fitting"] = to_json(skull);
  write_skull_fitting(skull, html);
  progress.advance();
  const FaceFitting face = face_fitting(models.sculptor, split.test, o.lambda, o.face_totals);
  if (!face.rows.empty()) J["face_fitting"] = to_json(face);
  write_face_fitting(face, html);
  progress.advance();
  const Completion comp = completion(models.sculptor, split.test, o.lambda);
  J["completion"] = to_json(comp);
  write_completion(comp, html);
  progress.advance();
  if (const std::optional<PoseFitting> pose = pose_fitting(split.train, split.test, o.lambda)) {
    J["pose_fitting"] = to_json(*pose);
    write_pose_fitting(*pose, o.lambda, html);
  }
  const std::optional<TraitCorrelation> traits = trait_correlation(model, models.sculptor, data);
  if (traits) J["trait_correlation"] = to_json(*traits);
  progress.advance();
  write_trait_correlation(traits, html);
  write_trait_renders(out, model, o, html);
  progress.advance();

  J["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  check_finite(J, "report");
  write_bytes_atomic(out / "report.json", J.dump(2));
  const std::string page = fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>sculptor evaluation: {}</title>\n"
      "<style>body{{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em}}"
      "table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:4px 8px;text-align:right}}"
      "figure{{display:inline-block;margin:0.5em}}img{{max-width:100%}}</style></head><body>\n"
      "<h1>Model evaluation: {}</h1>\n{}<p>All numbers: <a href=\"report.json\">report.json</a>; curves: "
      "<a href=\"curves_shape.csv\">curves_shape.csv</a>, <a href=\"curves_trait.csv\">curves_trait.csv</a>.</p>\n"
      "</body></html>\n",
      model.name, model.name, html.body);
  write_bytes_atomic(out / "index.html", page);
  spdlog::info("evaluate: report in {} ({:.1f} s)", (out / "index.html").string(), J["seconds"].get<double>());
  return J;
}

}  // namespace sculptor::eval
