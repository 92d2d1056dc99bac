#include "sculptor/eval/report.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/model/fit.hpp"
#include "sculptor/eval/metrics.hpp"
#include "sculptor/eval/plot.hpp"
#include "sculptor/learning/learn.hpp"
#include "sculptor/model/mesh_export.hpp"
#include "sculptor/render/contact_sheet.hpp"
#include "sculptor/render/render.hpp"

namespace sculptor::eval {
namespace fs = std::filesystem;
using learning::RegisteredDataset;
namespace {

constexpr std::array<const char*, 4> kPlanFields{"bsso_mm", "lefort_advance_mm",
                                                 "lefort_impaction_mm", "genioplasty_mm"};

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

nlohmann::json ci_json(const MeanCi& c) {
  return {{"mean", c.mean}, {"ci95", c.half_width}, {"n", c.n}};
}
std::string ci_text(const MeanCi& c) { return fmt::format("{:.3f} &plusmn; {:.3f}", c.mean, c.half_width); }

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
  std::vector<int> train_rows, test_rows;
  for (int i = 0; i < N; ++i) (i < n_train ? train_rows : test_rows).push_back(i);
  const RegisteredDataset train = data.subset(train_rows), test = data.subset(test_rows);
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

  // Curves of the spaces learned from the training split.
  spdlog::info("evaluate: curves (compactness, generalization, specificity)");
  const SpaceCurves shape = space_curves(train.post, true, o.curves);
  const SpaceCurves trait = space_curves(train.post - train.pre, false, o.curves);
  auto as_double = [](const std::vector<int>& v) { return std::vector<double>(v.begin(), v.end()); };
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
    for (const auto& [name, c] : {std::pair{"shape (post-op)", &shape}, std::pair{"trait (post - pre)", &trait}}) {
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
  for (const auto& [name, c] : {std::pair{"shape", &shape}, std::pair{"trait", &trait}}) {
    write_csv(out / fmt::format("curves_{}.csv", name),
              {"components", "compactness", "generalization_rmse_mm", "generalization_sd_mm",
               "specificity_rmse_mm", "specificity_sd_mm"},
              {as_double(c->components), c->compactness, c->generalization_rmse_mm,
               c->generalization_sd_mm, c->specificity_rmse_mm, c->specificity_sd_mm});
    J["curves"][name] = {{"components", c->components}, {"compactness", c->compactness},
                         {"generalization_rmse_mm", c->generalization_rmse_mm},
                         {"specificity_rmse_mm", c->specificity_rmse_mm}};
  }

  // Appearance compactness: the model's own stored explained-variance fractions (the dataset
  // holds geometry only; the appearance PCA was learned from textures, learning/appearance.hpp).
  if (!model.appearance_explained_variance.empty()) {
    std::vector<double> k, cum;
    double c = 0;
    for (std::size_t i = 0; i < model.appearance_explained_variance.size(); ++i) {
      c += model.appearance_explained_variance[i];
      k.push_back(static_cast<double>(i + 1));
      cum.push_back(c);
    }
    Plot plot;
    plot.title = "Appearance compactness";
    plot.x_label = "number of components";
    plot.y_label = "explained variance (fraction)";
    PlotSeries ser;
    ser.name = "appearance (texture PCA)";
    ser.x = k;
    ser.y = cum;
    ser.color = series_color(2);
    plot.series.push_back(ser);
    write_plot(out, "compactness_appearance", plot);
    write_csv(out / "curves_appearance.csv", {"components", "compactness"}, {k, cum});
    J["curves"]["appearance"] = {{"components", k}, {"compactness", cum},
                                 {"source", model.appearance_source}};
    html.p(fmt::format("Appearance: {} components of a {}x{} texture PCA explain {:.1f} % of the "
                       "training variance ({}).",
                       model.num_appearance(), model.tex_width, model.tex_height, 100.0 * c,
                       model.appearance_source));
    html.img("compactness_appearance.png",
             "Appearance compactness (SVG: compactness_appearance.svg)");
  } else {
    html.p("Appearance: the model stores no appearance explained variance (no texture PCA).");
  }

  // Models of the ablations, learned from the training split.
  spdlog::info("evaluate: learning SCULPTOR and SCULPTOR-SIMPLE from {} training subjects", n_train);
  learning::LearnOptions lo;
  lo.num_shape = -1;
  lo.num_trait = -1;
  lo.name = "sculptor (training split)";
  lo.learn_pose = false;  // the protocol fits identity only
  // As `sculptor learn` does: the training scans may be taken with the jaw slightly open or an
  // expression (synthetic:N takes 15 % so); unneutralised, the shape and trait spaces absorb it.
  lo.neutralise.enabled = true;
  const SculptorModel full = learning::learn_model(train, lo);
  lo.variant = learning::ModelVariant::Simple;
  lo.name = "sculptor-simple (training split)";
  const SculptorModel simple = learning::learn_model(train, lo);

  auto fit_errors = [&](const SculptorModel& m, const FitOptions& fo, const std::vector<std::string>& eval_parts,
                        bool pre) {
    const LinearFitter fitter(m, fo);
    std::vector<double> errs;
    for (int i = 0; i < n_test; ++i) {
      const Eigen::VectorXd y = (pre ? test.pre : test.post).row(i).transpose();
      const FitResult r = fitter.fit(y);
      errs.push_back(distance_stats(vertex_distances(parts_coords(r.vertices, m, eval_parts),
                                                  parts_coords(y, m, eval_parts))).mean_mm);
    }
    return errs;
  };

  // Skull fitting: SIMPLE vs SCULPTOR at equal component totals.
  spdlog::info("evaluate: skull fitting on {} test subjects", n_test);
  const std::vector<std::string> skull{"mandible", "maxilla"};
  html.h2("Skull fitting (test split)");
  std::vector<std::vector<std::string>> rows;
  for (const bool pre : {true, false}) {
    FitOptions fo;
    fo.parts = skull;
    fo.lambda_shape = fo.lambda_trait = o.lambda;
    const std::vector<double> es = fit_errors(simple, fo, skull, pre), ef = fit_errors(full, fo, skull, pre);
    std::vector<double> diff;
    for (std::size_t i = 0; i < es.size(); ++i) diff.push_back(es[i] - ef[i]);
    const MeanCi cs = mean_ci95(es), cf = mean_ci95(ef), cd = mean_ci95(diff);
    const char* state = pre ? "pre" : "post";
    J["skull_fitting"][state] = {{"simple_mean_mm", ci_json(cs)}, {"sculptor_mean_mm", ci_json(cf)},
                                 {"simple_minus_sculptor_mm", ci_json(cd)},
                                 {"simple_components", simple.num_shape()},
                                 {"sculptor_components", full.num_shape() + full.num_trait()}};
    rows.push_back({state, fmt::format("{} shape", simple.num_shape()), ci_text(cs),
                    fmt::format("{} shape + {} trait", full.num_shape(), full.num_trait()), ci_text(cf),
                    ci_text(cd)});
  }
  html.table({"scans", "SIMPLE components", "SIMPLE error (mm)", "SCULPTOR components",
              "SCULPTOR error (mm)", "SIMPLE - SCULPTOR (mm, paired)"},
             rows);
  html.p("Error: mean per-vertex distance over the mandible and maxilla (the paper's tables call it "
         "MSE, in mm), mean &plusmn; 95 % confidence half-width over the test subjects. The paper "
         "reports 2.01/2.04 (SIMPLE) vs 1.77/1.77 mm (SCULPTOR), pre/post, on LUCY.");

  // Face fitting: shape-only vs shape + trait at equal totals.
  spdlog::info("evaluate: face fitting");
  html.h2("Face fitting (test split)");
  rows.clear();
  for (int total : o.face_totals) {
    const int half = total / 2;
    if (total > full.num_shape() || total - half > full.num_trait() || half < 1) continue;
    for (const bool pre : {true, false}) {
      FitOptions so, st;
      so.parts = st.parts = {"face"};
      so.lambda_shape = so.lambda_trait = st.lambda_shape = st.lambda_trait = o.lambda;
      so.num_shape = total;
      so.num_trait = 0;
      st.num_shape = half;
      st.num_trait = total - half;
      auto rmse = [&](const FitOptions& fo) {
        const LinearFitter fitter(full, fo);
        std::vector<double> e;
        for (int i = 0; i < n_test; ++i) {
          const Eigen::VectorXd y = (pre ? test.pre : test.post).row(i).transpose();
          e.push_back(distance_stats(vertex_distances(parts_coords(fitter.fit(y).vertices, full, {"face"}),
                                                   parts_coords(y, full, {"face"}))).rms_mm);
        }
        return mean_ci95(e);
      };
      const MeanCi a = rmse(so), b = rmse(st);
      const char* state = pre ? "pre" : "post";
      J["face_fitting"][fmt::format("total_{}", total)][state] = {{"shape_only_rmse_mm", ci_json(a)},
                                                                  {"shape_trait_rmse_mm", ci_json(b)}};
      rows.push_back({std::to_string(total), state, ci_text(a), fmt::format("{} + {}", half, total - half), ci_text(b)});
    }
  }
  html.table({"components", "scans", "shape only: face RMSE (mm)", "shape + trait", "shape + trait: face RMSE (mm)"},
             rows);

  // Completion: predict a missing bone from the rest.
  spdlog::info("evaluate: skull completion");
  html.h2("Completion of a missing bone (test split, SCULPTOR)");
  rows.clear();
  for (const auto& [missing, observed] :
       {std::pair<std::string, std::vector<std::string>>{"maxilla", {"mandible", "face"}},
        std::pair<std::string, std::vector<std::string>>{"mandible", {"maxilla", "face"}}}) {
    FitOptions fo;
    fo.parts = observed;
    fo.lambda_shape = fo.lambda_trait = o.lambda;
    const LinearFitter fitter(full, fo);
    const ModelPart& part = full.parts[static_cast<std::size_t>(full.find_part(missing))];
    for (const bool pre : {true, false}) {
      std::vector<double> haus, mean;
      for (int i = 0; i < n_test; ++i) {
        const Eigen::VectorXd y = (pre ? test.pre : test.post).row(i).transpose();
        const Eigen::VectorXd pred = part_coords(fitter.fit(y).vertices, part), truth = part_coords(y, part);
        haus.push_back(chamfer_hausdorff(as_points(pred), as_points(truth)).hausdorff_mm);
        mean.push_back(distance_stats(vertex_distances(pred, truth)).mean_mm);
      }
      const char* state = pre ? "pre" : "post";
      J["completion"][missing][state] = {{"hausdorff_mm", ci_json(mean_ci95(haus))},
                                         {"mean_vertex_error_mm", ci_json(mean_ci95(mean))}};
      rows.push_back({missing, state, ci_text(mean_ci95(haus)), ci_text(mean_ci95(mean))});
    }
  }
  html.table({"missing", "scans", "Hausdorff (mm)", "mean per-vertex error (mm)"}, rows);
  html.p("Paper (SCULPTOR-2, LUCY): missing maxilla 2.149/2.156 mm, missing mandible 2.259/2.193 mm "
         "Hausdorff, pre/post.");

  // Fitting with pose: the test split's jaw-open scans (face observed, skull predicted).
  if (!test.posed.empty()) {
    spdlog::info("evaluate: fitting with pose, {} jaw-open test scans", test.posed.size());
    html.h2("Fitting with pose (test split, jaw-open scans, SCULPTOR)");
    // SCULPTOR with W and P learned from the training split's jaw-open scans (the identity
    // tables above fit neutral scans, where W and P play no part).
    learning::LearnOptions lp;
    lp.num_shape = -1;
    lp.num_trait = -1;
    lp.name = "sculptor with W, P (training split)";
    lp.neutralise.enabled = true;
    const SculptorModel pm = learning::learn_model(train, lp);
    FitOptions fo;
    fo.parts = {"face"};
    fo.lambda_shape = fo.lambda_trait = o.lambda;
    const LinearFitter closed(pm, fo);
    const PoseFitter posed(pm, fo);
    const ModelPart& face = pm.parts[static_cast<std::size_t>(pm.find_part("face"))];
    const ModelPart& mand = pm.parts[static_cast<std::size_t>(pm.find_part("mandible"))];
    std::vector<double> face0, face1, mand0, mand1, opening;
    for (const learning::PosedScan& scan : test.posed) {
      const Eigen::VectorXd& y = scan.vertices;
      const Eigen::VectorXd a = closed.fit(y).vertices;
      const PoseFitResult b = posed.fit(y);
      face0.push_back(distance_stats(vertex_distances(part_coords(a, face), part_coords(y, face))).rms_mm);
      face1.push_back(distance_stats(vertex_distances(part_coords(b.vertices, face), part_coords(y, face))).rms_mm);
      mand0.push_back(distance_stats(vertex_distances(part_coords(a, mand), part_coords(y, mand))).mean_mm);
      mand1.push_back(distance_stats(vertex_distances(part_coords(b.vertices, mand), part_coords(y, mand))).mean_mm);
      if (scan.truth.contains("opening_deg"))
        opening.push_back(b.jaw_rot.norm() * 180.0 / 3.14159265358979323846 -
                          std::abs(scan.truth["opening_deg"].get<double>()));
    }
    J["pose_fitting"] = {{"scans", test.posed.size()},
                         {"pose_space_learned", pm.posedirs_learned},
                         {"without_pose", {{"face_rmse_mm", ci_json(mean_ci95(face0))},
                                           {"mandible_mean_mm", ci_json(mean_ci95(mand0))}}},
                         {"with_pose", {{"face_rmse_mm", ci_json(mean_ci95(face1))},
                                        {"mandible_mean_mm", ci_json(mean_ci95(mand1))}}}};
    if (opening.size() >= 2) J["pose_fitting"]["opening_error_deg"] = ci_json(mean_ci95(opening));
    html.table({"fit", "face RMSE (mm, fitted)", "mandible mean error (mm, predicted)"},
               {{"beta, gamma (theta = 0)", ci_text(mean_ci95(face0)), ci_text(mean_ci95(mand0))},
                {"beta, gamma, jaw theta", ci_text(mean_ci95(face1)), ci_text(mean_ci95(mand1))}});
    html.p(fmt::format(
        "{} jaw-open scans of the test subjects, the face fitted (lambda {}), the skull predicted, "
        "by SCULPTOR with W and P learned from the training split's jaw-open scans ({}). With "
        "pose: the jaw rotation about the condyle midpoint and its translation are fitted with "
        "beta and gamma (model/fit.hpp, PoseFitter).{}",
        test.posed.size(), o.lambda,
        pm.posedirs_learned ? "learned" : "none there: rule W, P = 0",
        opening.size() >= 2
            ? fmt::format(" Fitted jaw rotation minus the generator's opening: {} deg.",
                          ci_text(mean_ci95(opening)))
            : std::string()));
  }

  // Trait meaning: coefficients of the training offsets against the surgery plans.
  const bool compatible = model.num_vertices() == data.num_vertices() && model.num_trait() > 0;
  const SculptorModel& tm = compatible ? model : full;
  const int kt = std::min(tm.num_trait(), 5);
  html.h2("What the trait components mean");
  const bool planned = std::any_of(data.plans.begin(), data.plans.end(), [](const nlohmann::json& p) { return !p.empty(); });
  if (kt > 0 && !planned) {
    html.p("The dataset has no surgery plans (no subject has a plan.json): no correlation of the trait "
           "components with what was done.");
    J["trait_correlation"] = "no surgery plans in the dataset";
  }
  if (kt > 0 && planned) {
    const Eigen::MatrixXd Dk = tm.traitdirs.leftCols(kt).cast<double>();
    const Eigen::LDLT<Eigen::MatrixXd> proj(Dk.transpose() * Dk);
    std::vector<std::vector<double>> coeff(static_cast<std::size_t>(kt));
    std::vector<std::vector<double>> plan(kPlanFields.size());
    for (int i = 0; i < N; ++i) {
      const Eigen::VectorXd d = (data.post.row(i) - data.pre.row(i)).transpose();
      const Eigen::VectorXd g = proj.solve(Dk.transpose() * d);
      for (int k = 0; k < kt; ++k) coeff[static_cast<std::size_t>(k)].push_back(g(k));
      for (std::size_t f = 0; f < kPlanFields.size(); ++f)
        plan[f].push_back(data.plans[static_cast<std::size_t>(i)].value(kPlanFields[f], 0.0));
    }
    rows.clear();
    for (int k = 0; k < kt; ++k) {
      std::vector<std::string> r{std::to_string(k + 1)};
      for (std::size_t f = 0; f < kPlanFields.size(); ++f) {
        const double c = pearson_correlation(coeff[static_cast<std::size_t>(k)], plan[f]);
        J["trait_correlation"][fmt::format("component_{}", k + 1)][kPlanFields[f]] = c;
        r.push_back(fmt::format("{:+.2f}", c));
      }
      rows.push_back(r);
    }
    std::vector<std::string> head{"trait component"};
    for (const char* f : kPlanFields) head.emplace_back(f);
    html.p(fmt::format("Pearson correlation over all {} subjects of each trait coefficient of d = post - pre "
                       "(least-squares projection on {}'s trait basis) with the surgery plan.",
                       N, compatible ? "the evaluated model" : "the training-split model"));
    html.table(head, rows);
  }

  // Renders of the evaluated model's leading trait components at +-2 sd.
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
