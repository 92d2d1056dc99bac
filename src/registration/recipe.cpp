#include "sculptor/registration/recipe.hpp"

#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>

#include "sculptor/core/error.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/embedded_deformation.hpp"
#include "sculptor/registration/icp.hpp"
#include "sculptor/registration/laplacian_registration.hpp"
#include "sculptor/registration/nicp.hpp"

namespace sculptor::registration {

void PartRegistrationOptions::validate() const {
  auto one_of = [](const std::string& v, std::initializer_list<const char*> set) {
    return std::any_of(set.begin(), set.end(), [&](const char* s) { return v == s; });
  };
  SCULPTOR_CHECK(one_of(part, {"mandible", "maxilla", "face"}), InvalidArgument,
                 "register: part '{}' is not mandible, maxilla or face", part);
  SCULPTOR_CHECK(one_of(method, {"paper", "nicp", "rigid"}), InvalidArgument,
                 "register: method '{}' is not paper, nicp or rigid", method);
  SCULPTOR_CHECK(one_of(stages, {"refined", "paper"}), InvalidArgument,
                 "register: stages '{}' is not refined or paper", stages);
  SCULPTOR_CHECK(!shape_prior || method == "paper", InvalidArgument,
                 "register: the shape prior needs method paper (not {})", method);
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "register: threads must be >= 0");
  placement.validate();
}

namespace {

// The model's shape space moved with the template by a rigid pre-alignment.
ShapePrior moved(const ShapePrior& in, const SimilarityTransform& T) {
  ShapePrior p = in;
  for (Eigen::Index i = 0; i < p.mean.size() / 3; ++i) {
    p.mean.segment<3>(3 * i) = T.apply(Eigen::Vector3d(p.mean.segment<3>(3 * i)));
    p.basis.middleRows<3>(3 * i) = (T.s * T.R * p.basis.middleRows<3>(3 * i)).eval();
  }
  return p;
}

EmbeddedDeformationOptions bone_options(const PartRegistrationOptions& o) {
  return o.part == "maxilla" ? EmbeddedDeformationOptions::maxilla() : EmbeddedDeformationOptions::mandible();
}

}  // namespace

PartRegistration register_part(const TriMesh& template_mesh, const TriMesh& scan_in,
                               const LandmarkPairs& landmarks, const PartRegistrationOptions& o,
                               const ShapePrior* prior, const Eigen::VectorXd& reg_weights,
                               const std::string& template_name, const std::string& scan_name) {
  o.validate();
  check_registration_mesh(template_mesh, template_name.c_str());
  PartRegistration out;
  TriMesh scan = scan_in;
  LandmarkPairs lm = landmarks;
  if (o.repair_scan || o.strict) {
    SCULPTOR_CHECK(scan.V.rows() >= 3 && scan.F.rows() >= 1, InvalidArgument,
                   "{}: the mesh is empty ({} vertices, {} triangles)", scan_name, scan.V.rows(), scan.F.rows());
    SCULPTOR_CHECK(scan.V.allFinite(), InvalidArgument, "{}: non-finite vertex coordinates", scan_name);
    const double template_size = (template_mesh.V.colwise().maxCoeff() - template_mesh.V.colwise().minCoeff()).norm();
    out.scan_unit_scale = guess_unit_scale(scan, template_size);
    if (out.scan_unit_scale != 1.0) {
      scan.V *= out.scan_unit_scale;
      lm.on_target *= out.scan_unit_scale;
      spdlog::warn("{}: {:.3g} units across, the template {:.0f} mm: read as {} and scaled by {}",
                   scan_name, (scan_in.V.colwise().maxCoeff() - scan_in.V.colwise().minCoeff()).norm(), template_size,
                   out.scan_unit_scale == 10 ? "cm" : out.scan_unit_scale == 1000 ? "m" : "inches", out.scan_unit_scale);
    }
    // One repair, on a copy: kept unless strict refuses what it found.
    TriMesh repaired = scan;
    out.scan_repair = repair_mesh(repaired, o.repair);
    const bool defects = out.scan_repair.changed();
    SCULPTOR_CHECK(!o.strict || (!defects && out.scan_unit_scale == 1.0), InvalidArgument,
                   "{}: {}{} (strict: repair the mesh first, or register without --strict)", scan_name,
                   defects ? out.scan_repair.summary() : std::string("no defects"),
                   out.scan_unit_scale != 1.0 ? fmt::format("; its size suggests units {}x smaller than mm", out.scan_unit_scale) : std::string());
    if (defects) {
      scan = std::move(repaired);
      spdlog::warn("{}: repaired: {}", scan_name, out.scan_repair.summary());
    }
  }
  check_registration_mesh(scan, scan_name.c_str(), o.allow_nonmanifold);
  SCULPTOR_CHECK(!o.shape_prior || prior != nullptr, InvalidArgument,
                 "register: the shape prior needs a model template ({} has no shape space)", template_name);
  SCULPTOR_CHECK(reg_weights.size() == 0 || reg_weights.size() == template_mesh.V.rows(), InvalidArgument,
                 "register: {} E_reg weights for {} template vertices", reg_weights.size(), template_mesh.V.rows());
  TriMesh templ = template_mesh;
  // Without landmarks: a rigid placement first, so that the non-rigid stages start close.
  SimilarityTransform pre_alignment;
  if (lm.size() == 0) {
    PlacementOptions po = o.placement;
    po.threads = o.threads;
    out.placement = place_rigidly(templ, scan, po);
    pre_alignment = out.placement->transform;
    templ.V = pre_alignment.apply(templ.V);
    spdlog::info("register: no landmarks; placed by {} (score {:.2f} mm; candidates {})", out.placement->chosen,
                 out.placement->score_mm, fmt::join(out.placement->candidate_scores_mm, ", "));
  }
  CorrespondenceOptions corr;
  corr.allow_nonmanifold_target = o.allow_nonmanifold;
  corr.match_boundaries = o.match_rims;
  const bool face = o.part == "face";
  RegistrationResult& r = out.result;
  if (o.shape_prior) {
    ShapePriorFitOptions fo;
    fo.threads = o.threads;
    fo.repair_folds = false;  // the stages' fold guard repairs against the original template
    fo.correspondences = corr;
    out.prior_fit = fit_shape_prior(templ, moved(*prior, pre_alignment), scan, lm, fo);
    spdlog::info("register: shape prior ({} components) fitted in {} iterations, {:.1f} s, mean {:.3f} mm",
                 prior->components(), out.prior_fit->iterations, out.prior_fit->seconds,
                 out.prior_fit->mean_distance_mm);
    // Non-rigid stages from the fit, in the scan's frame; the fold guard measures against the
    // original template (shape_prior.hpp).
    TriMesh start = templ;
    start.V = out.prior_fit->alignment.apply(out.prior_fit->mesh.V);
    const Eigen::MatrixX3d guard = out.prior_fit->alignment.apply(templ.V);
    if (face) {
      LaplacianRegistrationOptions opts = o.stages == "refined" ? LaplacianRegistrationOptions::after_prior()
                                                                : LaplacianRegistrationOptions{};
      opts.threads = o.threads;
      opts.align_landmarks = false;
      opts.fold_reference = guard;
      opts.correspondences = corr;
      r = register_laplacian(start, scan, lm, opts);
    } else {
      EmbeddedDeformationOptions opts = bone_options(o);
      opts.node_spacing_mm = bone_schedule_after_prior(o.part == "maxilla");
      opts.threads = o.threads;
      opts.align_landmarks = false;
      opts.fold_reference = guard;
      opts.correspondences = corr;
      r = register_embedded_deformation(start, scan, lm, opts, reg_weights);
    }
    r.initial_alignment = out.prior_fit->alignment;
    r.seconds += out.prior_fit->seconds;
  } else if (o.method == "paper") {
    const bool refined = o.stages == "refined";
    if (face) {
      LaplacianRegistrationOptions opts = refined ? LaplacianRegistrationOptions::refined() : LaplacianRegistrationOptions{};
      opts.threads = o.threads;
      opts.correspondences = corr;
      if (o.face_coarse_ed && opts.embedded_spacing_mm.empty()) opts.embedded_spacing_mm = {50.0, 20.0, 8.0};
      r = register_laplacian(templ, scan, lm, opts);
    } else {
      EmbeddedDeformationOptions opts = bone_options(o);
      // The maxilla keeps the paper's 4 stages: on the 20-subject table the 8-stage schedule
      // was worse there (docs/registration.md).
      if (refined && o.part == "mandible") opts.node_spacing_mm = EmbeddedDeformationOptions::refined_schedule();
      opts.threads = o.threads;
      opts.correspondences = corr;
      r = register_embedded_deformation(templ, scan, lm, opts, reg_weights);
    }
  } else if (o.method == "nicp") {
    NicpOptions opts;
    opts.threads = o.threads;
    opts.correspondences.allow_nonmanifold_target = o.allow_nonmanifold;
    r = register_nicp(templ, scan, lm, opts);
  } else {  // rigid: landmark Procrustes + trimmed point-to-plane ICP
    const auto t0 = std::chrono::steady_clock::now();
    r.mesh = templ;
    if (lm.size() >= 3)
      r.initial_alignment = procrustes(evaluate_locations(templ.V, templ.F, lm.on_template), lm.on_target);
    const IcpResult icp_r = icp(templ, scan, {.threads = o.threads}, r.initial_alignment);
    r.mesh.V = icp_r.transform.apply(templ.V);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  SCULPTOR_CHECK(r.mesh.V.allFinite(), NumericalError, "register: non-finite result");
  // Flips are counted against the rigidly aligned template (same frame as the result).
  out.quality = triangle_quality(r.mesh.V, r.initial_alignment.apply(templ.V), templ.F);
  r.initial_alignment = r.initial_alignment * pre_alignment;
  out.distance_mm = surface_distances(r.mesh.V, scan, o.threads);
  return out;
}

}  // namespace sculptor::registration
