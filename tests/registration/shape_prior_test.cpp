// The model-prior stage (shape_prior.hpp): PCA of training shapes, closest-point fit of the
// shape space to a re-meshed scan, then the refined non-rigid stages from the fitted template.
// The prior is learned from generator seeds 1000.. (pre/post), disjoint from the test subject
// (seed 100), so the test subject is never in the training set.
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/registration/shape_prior.hpp"

#include <gtest/gtest.h>

#include <map>
#include <utility>

#include "lucy_fixture.hpp"
#include "sculptor/anatomy/surgery.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/registration/embedded_deformation.hpp"
#include "sculptor/registration/laplacian_registration.hpp"

namespace sa = sculptor::anatomy;
namespace sr = sculptor::registration;

namespace {

sa::AnatomyOptions coarse() {
  return {sa::AnatomyResolution::coarse(), 0, {}};
}

// Training shapes of one part: seeds first.., pre- and post-op (subjects generated once per
// test binary and shared by the parts).
std::vector<Eigen::MatrixX3d> training_shapes(sa::Part part, int first, int count) {
  static std::map<std::pair<int, int>, std::vector<sa::Subject>> cache;
  auto it = cache.find({first, count});
  if (it == cache.end()) {
    std::vector<sa::Subject> subjects;
    for (int k = 0; k < count; ++k) {
      const auto seed = static_cast<std::uint64_t>(first + k);
      sa::Subject pre = sa::generate_subject(sa::sample_params(seed), coarse());
      subjects.push_back(sa::apply_surgery(pre, sa::sample_plan(seed, sa::measure(pre))));
      subjects.push_back(std::move(pre));
    }
    it = cache.emplace(std::make_pair(first, count), std::move(subjects)).first;
  }
  std::vector<Eigen::MatrixX3d> shapes;
  for (const sa::Subject& s : it->second) shapes.push_back(sculptor::test::part_mesh(s, part).V);
  return shapes;
}

double corr(const Eigen::MatrixX3d& V, const sculptor::test::RegistrationCase& c) {
  return sculptor::pointwise_distances(V, c.truth.V).mean();
}

}  // namespace

TEST(ShapePrior, PcaRecoversALowRankFamily) {
  // Shapes = base + a u + b w: two components carry all the variance.
  Eigen::MatrixX3d base = Eigen::MatrixX3d::Random(50, 3), u = Eigen::MatrixX3d::Random(50, 3),
                   w = Eigen::MatrixX3d::Random(50, 3);
  std::vector<Eigen::MatrixX3d> shapes;
  for (int k = 0; k < 10; ++k) shapes.push_back(base + (k - 4.5) * u + ((k * 7) % 10 - 4.5) * w);
  const sr::ShapePrior p = sr::build_shape_prior(shapes, 20);
  EXPECT_EQ(p.components(), 2);
  EXPECT_EQ(p.vertices(), 50);
  EXPECT_NO_THROW(p.validate(50));
  EXPECT_THROW(p.validate(49), sculptor::InvalidArgument);
  EXPECT_THROW(sr::build_shape_prior({base}, 5), sculptor::InvalidArgument);
  EXPECT_THROW(sr::build_shape_prior({base, Eigen::MatrixX3d::Zero(49, 3)}, 5),
               sculptor::InvalidArgument);
  EXPECT_THROW(sr::build_shape_prior({base, base}, 5), sculptor::InvalidArgument);  // no variance
}

// Far subject 100 (pre-op) against the mean-subject template, face, coarse: the refined stages
// alone slide over the cheeks and forehead (1.16 mm, FarSubjectRefinedStages); from the fitted
// shape space they start at the right correspondence (then LaplacianRegistrationOptions::
// after_prior, from the fit in the scan frame, guarded against the original template).
TEST(ShapePrior, FaceFromPriorMeetsTheGoal) {
  const sa::Subject a = sa::generate_subject(sa::AnatomyParams{}, coarse());
  const sa::Subject b = sa::generate_subject(sa::sample_params(100), coarse());
  const int nv = static_cast<int>(a.face.V.rows());
  const auto c = sculptor::test::make_case(a, b, sa::Part::Face, 2 * nv, 0.02, 0.0, 200);
  const sr::ShapePrior prior = sr::build_shape_prior(training_shapes(sa::Part::Face, 1000, 50), 80);
  sr::ShapePriorFitOptions fo;
  fo.correspondences.match_boundaries = true;
  const sr::ShapePriorFit fit =
      sr::fit_shape_prior(c.template_mesh, prior, c.target, c.landmarks, fo);
  ASSERT_TRUE(fit.mesh.V.allFinite());
  const double fit_corr = corr(fit.alignment.apply(fit.mesh.V), c);
  const double start_corr = corr(
      sr::procrustes(
          sr::evaluate_locations(c.template_mesh.V, c.template_mesh.F, c.landmarks.on_template),
          c.landmarks.on_target)
          .apply(c.template_mesh.V),
      c);
  auto o = sr::LaplacianRegistrationOptions::after_prior();
  o.correspondences.match_boundaries = true;
  o.fold_reference = fit.alignment.apply(c.template_mesh.V);
  sculptor::TriMesh start = fit.mesh;
  start.V = fit.alignment.apply(fit.mesh.V);
  const auto r = sr::register_laplacian(start, c.target, c.landmarks, o);
  const double final_corr = corr(r.mesh.V, c);
  const double surface = sculptor::surface_distances(r.mesh.V, c.target).mean();
  const auto q = sculptor::triangle_quality(r.mesh.V, o.fold_reference, c.template_mesh.F);
  std::printf(
      "face prior: %d components, start %.3f mm, fit %.3f mm (%d it, %.2f s), + stages %.3f mm, "
      "surface %.3f mm, flipped %d, degenerate %d\n",
      prior.components(), start_corr, fit_corr, fit.iterations, fit.seconds, final_corr, surface,
      q.flipped, q.degenerate);
  EXPECT_LT(fit_corr, 0.5 * start_corr);
  // Goal 0.8. Measured 0.264 with anatomy builder 9 and 0.398 with builder 12 (the session-5
  // mandible changes also move the face laid over it; why this subject got harder is not known).
  // Refined stages alone: 1.16.
  EXPECT_LE(final_corr, 0.45);
  EXPECT_LE(surface, 0.1);
  EXPECT_EQ(q.flipped, 0);
  EXPECT_EQ(q.degenerate, 0);
}

// The bones of the same far subject: fit, then the short schedules after it
// (bone_schedule_after_prior), from the fit in the scan frame, guarded against the original.
TEST(ShapePrior, BonesFromPrior) {
  const sa::Subject a = sa::generate_subject(sa::AnatomyParams{}, coarse());
  const sa::Subject b = sa::generate_subject(sa::sample_params(100), coarse());
  for (const sa::Part part : {sa::Part::Mandible, sa::Part::Maxilla}) {
    const bool maxilla = part == sa::Part::Maxilla;
    const int nv = static_cast<int>(sculptor::test::part_mesh(a, part).V.rows());
    const auto c = sculptor::test::make_case(a, b, part, 2 * nv, 0.02, 0.0, 200);
    const sr::ShapePrior prior = sr::build_shape_prior(training_shapes(part, 1000, 50), 80);
    sr::ShapePriorFitOptions fo;
    fo.repair_folds = false;
    const sr::ShapePriorFit fit =
        sr::fit_shape_prior(c.template_mesh, prior, c.target, c.landmarks, fo);
    sculptor::TriMesh start = fit.mesh;
    start.V = fit.alignment.apply(fit.mesh.V);
    auto o = maxilla ? sr::EmbeddedDeformationOptions::maxilla()
                     : sr::EmbeddedDeformationOptions::mandible();
    o.node_spacing_mm = sr::bone_schedule_after_prior(maxilla);
    o.align_landmarks = false;
    o.fold_reference = fit.alignment.apply(c.template_mesh.V);
    const auto r = sr::register_embedded_deformation(start, c.target, c.landmarks, o);
    const double final_corr = corr(r.mesh.V, c);
    const double surface = sculptor::surface_distances(r.mesh.V, c.target).mean();
    const auto q = sculptor::triangle_quality(r.mesh.V, o.fold_reference, c.template_mesh.F);
    std::printf(
        "%s prior: %d components, fit %.3f mm, + stages %.3f mm, surface %.3f mm, flipped %d, "
        "degenerate %d\n",
        maxilla ? "maxilla" : "mandible", prior.components(), corr(start.V, c), final_corr, surface,
        q.flipped, q.degenerate);
    // measured 0.281 / 0.097 (goal 0.5); the maxilla fit alone is 0.153: the fold guard
    // repairs 12 sliver triangles the fit folds, and that costs accuracy (docs/registration.md)
    EXPECT_LE(final_corr, maxilla ? 0.33 : 0.12);
    EXPECT_LE(surface, 0.1);
    EXPECT_EQ(q.flipped, 0);
    EXPECT_EQ(q.degenerate, 0);
  }
}

TEST(ShapePrior, BadInputIsAClearError) {
  const sa::Subject a = sa::generate_subject(sa::AnatomyParams{}, coarse());
  const auto c = sculptor::test::make_case(a, a, sa::Part::Face, 3000, 0.02);
  sr::ShapePrior wrong;
  wrong.mean = Eigen::VectorXd::Zero(9);
  wrong.basis = Eigen::MatrixXd::Ones(9, 1);
  EXPECT_THROW(sr::fit_shape_prior(c.template_mesh, wrong, c.target, c.landmarks),
               sculptor::InvalidArgument);
  sr::ShapePriorFitOptions bad;
  bad.lambda_shape = 0;
  const sr::ShapePrior p = sr::build_shape_prior(training_shapes(sa::Part::Face, 1000, 2), 3);
  EXPECT_THROW(sr::fit_shape_prior(c.template_mesh, p, c.target, c.landmarks, bad),
               sculptor::InvalidArgument);
}
