// Archaeological skeletal completion (applications.hpp; paper, "Archaeological Skeletal Facial
// Completion"): E_Ava = E_vert + lambda_b E_beta over the surviving parts, the rest predicted;
// diverse variants minimise E_vert + lambda_b E_beta + lambda_g0 |gamma - gamma_0|^2. The prior
// centre gamma_0 is put into the template (T + D gamma_0, gamma = gamma_0 + gamma'), so that the
// fitters' zero-centred prior on gamma' is exactly E_gamma0 and nothing else changes: the joint
// regressor acts on the same personalised template.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <random>

#include "sculptor/applications.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

bool has(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

// The scan moved into the model frame by a fit's placement.
Scan in_model_frame(const Scan& scan, const HeadFit& f) {
  Scan out = scan;
  if (f.method == "vertex") return out;
  for (auto& [name, mesh] : out.parts) mesh.V = scan_to_model(f, mesh.V);
  out.landmarks.reset();
  return out;
}

}  // namespace

Completion complete_head(const SculptorModel& model, const Scan& partial, const CompletionOptions& o) {
  SCULPTOR_CHECK(o.lambda_shape >= 0 && o.lambda_trait0 >= 0 && o.trait0_sd >= 0 && o.variants >= 0, InvalidArgument,
                 "complete: lambda_shape {}, lambda_trait0 {}, trait0_sd {} and variants {} must be >= 0", o.lambda_shape,
                 o.lambda_trait0, o.trait0_sd, o.variants);
  SCULPTOR_CHECK(o.variants == 0 || model.num_trait() > 0, InvalidArgument,
                 "complete: diverse variants need trait components; the model '{}' has none", model.name);
  Completion c;
  for (const auto& [name, mesh] : partial.parts) c.given.push_back(name);
  for (const ModelPart& p : model.parts)
    if (!has(c.given, p.name)) c.predicted.push_back(p.name);
  SCULPTOR_CHECK(!c.given.empty(), InvalidArgument, "complete: {} has no part meshes", partial.source);
  SCULPTOR_CHECK(!c.predicted.empty(), InvalidArgument,
                 "complete: {} already has every part ({}): nothing to predict", partial.source, c.given.size());

  HeadFitOptions f = o.fit;
  f.parts = c.given;
  f.lambda = o.lambda_shape;
  f.num_shape = o.num_shape;
  f.num_trait = o.fit_trait ? -1 : 0;  // E_Ava: beta only
  spdlog::info("complete: fitting beta to {} ({} given, {} predicted)", partial.source, c.given.size(),
               c.predicted.size());
  c.base = fit(model, partial, f);

  if (o.variants == 0) return c;
  const Scan placed = in_model_frame(partial, c.base);
  HeadFitOptions fv = f;
  fv.num_trait = -1;
  fv.lambda_trait = o.lambda_trait0;
  fv.place = false;
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<float> normal(0.0f, static_cast<float>(o.trait0_sd));
  SculptorModel shifted = model;
  for (int k = 0; k < o.variants; ++k) {
    CompletionVariant v;
    v.trait0 = Eigen::VectorXf::NullaryExpr(model.num_trait(), [&] { return normal(rng); });
    const Eigen::VectorXf offset = model.traitdirs * v.trait0;
    shifted.v_template = model.v_template + Eigen::Map<const VerticesF>(offset.data(), model.num_vertices(), 3);
    v.fit = fit(shifted, placed, fv);
    v.fit.params.trait += v.trait0;
    for (const std::string& part : c.given) v.given_rms_mm = std::max(v.given_rms_mm, part_rms_mm(v.fit, part));
    c.variants.push_back(std::move(v));
  }
  for (const std::string& part : c.predicted) {
    const ModelPart& mp = model.parts[static_cast<std::size_t>(model.find_part(part))];
    std::vector<double> spread;
    for (const CompletionVariant& v : c.variants) {
      double sum = 0;
      for (int i = 0; i < mp.num_vertices; ++i) {
        const Eigen::Index r = 3 * (mp.first_vertex + i);
        sum += (v.fit.vertices.segment<3>(r) - c.base.vertices.segment<3>(r)).norm();
      }
      spread.push_back(sum / mp.num_vertices);
    }
    c.variant_spread_mm.emplace_back(part, std::move(spread));
  }
  return c;
}

nlohmann::json Completion::report() const {
  nlohmann::json j;
  j["given"] = given;
  j["predicted"] = predicted;
  j["energy"] = "E_Ava = E_vert + lambda_beta E_beta (base); variants: + lambda_gamma0 |gamma - gamma_0|^2";
  j["base"] = base.report;
  for (const CompletionVariant& v : variants) {
    j["variants"].push_back({{"trait0", std::vector<float>(v.trait0.data(), v.trait0.data() + v.trait0.size())},
                             {"given_rms_mm", v.given_rms_mm},
                             {"report", v.fit.report}});
  }
  for (const auto& [part, s] : variant_spread_mm) j["variant_spread_mm"][part] = s;
  return j;
}

}  // namespace sculptor
