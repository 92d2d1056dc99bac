// Fitting with a jaw pose (PoseFitter): exact recovery of a model instance, agreement of the
// fit's own LBS with the model's forward pass, and bad input.
#include "sculptor/model/fit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/random_model.hpp"

namespace sculptor {
namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

SculptorModel small_model() {
  RandomModelOptions o;
  o.mandible_rows = 12, o.mandible_cols = 13;
  o.maxilla_rows = 12, o.maxilla_cols = 14;
  o.face_rows = 16, o.face_cols = 17;
  o.num_shape = 8, o.num_trait = 4;
  o.seed = 11;
  return make_random_model(o);
}

ModelParams truth_params() {
  ModelParams p;
  std::mt19937 rng(5);
  std::normal_distribution<float> n(0.0f, 1.0f);
  p.shape.resize(8);
  p.trait.resize(4);
  for (int i = 0; i < 8; ++i) p.shape(i) = n(rng);
  for (int i = 0; i < 4; ++i) p.trait(i) = n(rng);
  p.jaw_rot = Eigen::Vector3f(0.30f, 0.04f, -0.03f);  // 17.3 deg opening, small yaw and roll
  p.jaw_trans = Eigen::Vector3f(0.8f, -0.5f, 1.5f);
  return p;
}

Eigen::VectorXd forward(const SculptorModel& m, const ModelParams& p) {
  const VerticesF v = evaluate(m, p);
  return Eigen::Map<const Eigen::VectorXf>(v.data(), v.size()).cast<double>();
}

double mean_sq_over(const SculptorModel& m, const std::vector<std::string>& parts,
                    const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const std::vector<Eigen::Index> rows = part_rows(m, parts);
  double s = 0;
  for (const Eigen::Index r : rows) s += (a(r) - b(r)) * (a(r) - b(r));
  return s / (static_cast<double>(rows.size()) / 3.0);
}

}  // namespace

// An exact model instance (float forward pass, so the data carry ~1e-5 mm of rounding): without
// regularisation the fit recovers beta, gamma and theta. Tolerances: theta 0.05 deg, jaw
// translation 0.01 mm, coefficients 1e-3, every vertex 1e-3 mm.
TEST(PoseFit, RecoversAKnownInstanceFromEveryPart) {
  const SculptorModel m = small_model();
  const ModelParams truth = truth_params();
  const Eigen::VectorXd y = forward(m, truth);
  FitOptions fo;
  fo.lambda_shape = fo.lambda_trait = 0.0;
  const PoseFitResult r = PoseFitter(m, fo).fit(y);
  const double rot_err_deg = (r.jaw_rot - truth.jaw_rot.cast<double>()).norm() * kDeg;
  const double trans_err = (r.jaw_trans - truth.jaw_trans.cast<double>()).norm();
  const double vert_err = (r.vertices - y).cwiseAbs().maxCoeff();
  std::printf(
      "all parts: theta error %.2e deg, translation %.2e mm, max vertex %.2e mm, %d steps\n",
      rot_err_deg, trans_err, vert_err, r.iterations);
  EXPECT_LT(rot_err_deg, 0.05);
  EXPECT_LT(trans_err, 0.01);
  EXPECT_LT((r.shape - truth.shape.cast<double>()).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((r.trait - truth.trait.cast<double>()).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT(vert_err, 1e-3);
  EXPECT_LT(r.data_term, 1e-8);
}

// Only the face observed (the paper's face-only case): the jaw pose is seen through the lower
// face's jaw weights and correctives; the skull is predicted.
TEST(PoseFit, RecoversAKnownInstanceFromTheFaceOnly) {
  const SculptorModel m = small_model();
  const ModelParams truth = truth_params();
  const Eigen::VectorXd y = forward(m, truth);
  FitOptions fo;
  fo.parts = {"face"};
  fo.lambda_shape = fo.lambda_trait = 0.0;
  const PoseFitResult r = PoseFitter(m, fo).fit(y);
  const double rot_err_deg = (r.jaw_rot - truth.jaw_rot.cast<double>()).norm() * kDeg;
  const double vert_err = (r.vertices - y).cwiseAbs().maxCoeff();
  std::printf(
      "face only: theta error %.2e deg, translation %.2e mm, max vertex (whole head) %.2e mm\n",
      rot_err_deg, (r.jaw_trans - truth.jaw_trans.cast<double>()).norm(), vert_err);
  EXPECT_LT(rot_err_deg, 0.05);
  EXPECT_LT((r.jaw_trans - truth.jaw_trans.cast<double>()).norm(), 0.01);
  EXPECT_LT(vert_err, 1e-3);
}

// With the paper's lambda = 0.08 the fit is a compromise: its reported data term is the mean
// squared distance of the model's own forward pass (ModelEvaluator) to the target, i.e. the fit's
// double-precision LBS is the evaluator's; and fitting the pose beats LinearFitter (theta = 0).
TEST(PoseFit, DataTermMatchesTheForwardPassAndBeatsThePoseFreeFit) {
  const SculptorModel m = small_model();
  const Eigen::VectorXd y = forward(m, truth_params());
  FitOptions fo;
  fo.parts = {"face", "maxilla"};
  const PoseFitResult r = PoseFitter(m, fo).fit(y);
  const double measured = mean_sq_over(m, fo.parts, r.vertices, y);
  EXPECT_NEAR(r.data_term, measured, 1e-5 * measured + 1e-8);
  const double prior = 0.08 * (r.shape.squaredNorm() + r.trait.squaredNorm());
  EXPECT_NEAR(r.energy, r.data_term + prior, 1e-9 * r.energy);
  const FitResult lin = LinearFitter(m, fo).fit(y);
  const double lin_energy = mean_sq_over(m, fo.parts, lin.vertices, y) +
                            0.08 * (lin.shape.squaredNorm() + lin.trait.squaredNorm());
  std::printf("lambda 0.08: energy with pose %.4f, without %.4f\n", r.energy, lin_energy);
  EXPECT_LT(r.energy, 0.5 * lin_energy);
  // The template is T + S beta + D gamma, the evaluator's unposed shape.
  ModelParams rest;
  rest.shape = r.shape.cast<float>();
  rest.trait = r.trait.cast<float>();
  EXPECT_LT((forward(m, rest) - r.template_vertices).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(PoseFit, RotationOnlyKeepsTheTranslationZero) {
  const SculptorModel m = small_model();
  ModelParams truth = truth_params();
  truth.jaw_trans.setZero();
  PoseFitOptions po;
  po.jaw_translation = false;
  FitOptions fo;
  fo.lambda_shape = fo.lambda_trait = 0.0;
  const PoseFitResult r = PoseFitter(m, fo, po).fit(forward(m, truth));
  EXPECT_EQ(r.jaw_trans, Eigen::Vector3d::Zero());
  EXPECT_LT((r.jaw_rot - truth.jaw_rot.cast<double>()).norm() * kDeg, 0.05);
}

TEST(PoseFit, BadInputThrows) {
  const SculptorModel m = small_model();
  const PoseFitter fitter(m);
  EXPECT_THROW(fitter.fit(Eigen::VectorXd::Zero(6)), InvalidArgument);
  Eigen::VectorXd y = forward(m, ModelParams{});
  y(3 * m.parts[2].first_vertex + 1) = std::nan("");
  EXPECT_THROW(fitter.fit(y), InvalidArgument);
  FitOptions fo;
  fo.parts = {"ears"};
  EXPECT_THROW(PoseFitter(m, fo), InvalidArgument);
  PoseFitOptions po;
  po.max_iterations = 0;
  EXPECT_THROW(PoseFitter(m, {}, po), InvalidArgument);
}

}  // namespace sculptor
