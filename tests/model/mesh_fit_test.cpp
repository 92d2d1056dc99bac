// Fitting to scans in another topology and frame (fit_to_surfaces): a model instance re-meshed
// (each triangle split in four: the same surface, other vertices, shuffled), moved rigidly, and
// fitted back; bad input.
#include "sculptor/model/mesh_fit.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/random_model.hpp"

namespace sculptor {
namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

SculptorModel grid_model() {
  RandomModelOptions o;
  o.mandible_rows = 24, o.mandible_cols = 26;
  o.maxilla_rows = 24, o.maxilla_cols = 28;
  o.face_rows = 30, o.face_cols = 32;
  o.num_shape = 8, o.num_trait = 4;
  o.seed = 11;
  return make_random_model(o);
}

ModelParams instance(bool open_jaw) {
  ModelParams p;
  std::mt19937 rng(5);
  std::normal_distribution<float> n(0.0f, 1.0f);
  p.shape.resize(8);
  p.trait.resize(4);
  for (int i = 0; i < 8; ++i) p.shape(i) = n(rng);
  for (int i = 0; i < 4; ++i) p.trait(i) = n(rng);
  if (open_jaw) p.jaw_rot = Eigen::Vector3f(0.20f, 0.02f, -0.02f);  // 11.5 deg
  return p;
}

// The part's surface in another triangulation (midpoint 1-to-4 split, vertices shuffled), moved
// by (R, t): scan = R x + t.
ScanSurface remeshed(const SculptorModel& m, const VerticesF& v, const std::string& part,
                     const Eigen::Matrix3d& R, const Eigen::Vector3d& t, std::uint32_t seed) {
  const ModelPart& p = m.parts[static_cast<std::size_t>(m.find_part(part))];
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < p.num_vertices; ++i)
    pts.push_back(v.row(p.first_vertex + i).transpose().cast<double>());
  std::map<std::pair<int, int>, int> mid;
  auto midpoint = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    const auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    pts.push_back(0.5 * (pts[static_cast<std::size_t>(a)] + pts[static_cast<std::size_t>(b)]));
    return mid[key] = static_cast<int>(pts.size()) - 1;
  };
  std::vector<Eigen::Vector3i> tris;
  for (int f = 0; f < p.faces.rows(); ++f) {
    const int a = p.faces(f, 0), b = p.faces(f, 1), c = p.faces(f, 2);
    const int ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
    tris.insert(tris.end(), {{a, ab, ca}, {ab, b, bc}, {ca, bc, c}, {ab, bc, ca}});
  }
  std::vector<int> order(pts.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(seed));
  std::vector<int> new_id(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) new_id[static_cast<std::size_t>(order[i])] = static_cast<int>(i);
  ScanSurface s;
  s.part = part;
  s.V.resize(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < order.size(); ++i)
    s.V.row(static_cast<Eigen::Index>(i)) = (R * pts[static_cast<std::size_t>(order[i])] + t).transpose();
  s.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t f = 0; f < tris.size(); ++f)
    for (int c = 0; c < 3; ++c) s.F(static_cast<Eigen::Index>(f), c) = new_id[static_cast<std::size_t>(tris[f](c))];
  return s;
}

double rms_over(const SculptorModel& m, const std::string& part, const Eigen::VectorXd& a,
                const VerticesF& b) {
  const ModelPart& p = m.parts[static_cast<std::size_t>(m.find_part(part))];
  double s = 0;
  for (int i = 0; i < p.num_vertices; ++i)
    s += (a.segment<3>(3 * (p.first_vertex + i)) - b.row(p.first_vertex + i).transpose().cast<double>())
             .squaredNorm();
  return std::sqrt(s / p.num_vertices);
}

struct Moved {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};
Moved motion() {
  return {rodrigues(Eigen::Vector3d(0.03, -0.06, 0.04)), Eigen::Vector3d(2.0, -3.0, 1.5)};  // 4.3 deg
}

}  // namespace

// The whole head, closed jaw, moved 4.3 deg and 3.9 mm: the rigid placement and the surface are
// recovered. Measured: 12 rounds, rotation 0.008 deg, translation 0.004 mm, surfaces within
// 0.0024 mm RMS both ways, vertices 0.011 mm RMS. Tolerances: surface distances 0.02 mm,
// rotation 0.1 deg, translation 0.1 mm, vertices 0.1 mm RMS (closest points leave sliding along
// the surface free; the shape space's correlations and the prior, lambda = 1e-4 here, hold it).
TEST(MeshFit, RecoversARemeshedMovedInstance) {
  const SculptorModel m = grid_model();
  const ModelParams truth = instance(false);
  const VerticesF v = evaluate(m, truth);
  const Moved mv = motion();
  std::vector<ScanSurface> scans;
  for (const char* part : {"mandible", "maxilla", "face"})
    scans.push_back(remeshed(m, v, part, mv.R, mv.t, 3));
  FitOptions fo;
  fo.lambda_shape = fo.lambda_trait = 1e-4;
  const MeshFitResult r = fit_to_surfaces(m, scans, fo);
  // Scan -> model is the inverse of the motion.
  const Eigen::Matrix3d R_err = r.rotation * mv.R;
  const double rot_err_deg = Eigen::AngleAxisd(R_err).angle() * kDeg;
  const double trans_err = (r.rotation * mv.t + r.translation).norm();
  std::printf("%zu rounds (converged %d), rotation error %.4f deg, translation %.4f mm\n",
              r.rounds.size(), r.converged ? 1 : 0, rot_err_deg, trans_err);
  for (std::size_t k = 0; k < r.rounds.size(); k += 5)
    std::printf("  round %zu: RMS %.4f mm, %d matched, %d dropped\n", k, r.rounds[k].rms_mm,
                r.rounds[k].matched, r.rounds[k].dropped);
  for (const MeshFitPart& p : r.parts) {
    const double vert = rms_over(m, p.name, r.fit.vertices, v);
    std::printf("  %s: model->scan %.4f mm (max %.4f, %d of %d matched), scan->model %.4f (max %.4f); vertex RMS %.4f mm\n",
                p.name.c_str(), p.model_to_scan_rms_mm, p.model_to_scan_max_mm, p.matched, p.vertices,
                p.scan_to_model_rms_mm, p.scan_to_model_max_mm, vert);
    EXPECT_LT(p.model_to_scan_rms_mm, 0.02) << p.name;
    EXPECT_LT(p.scan_to_model_rms_mm, 0.02) << p.name;
    EXPECT_LT(vert, 0.1) << p.name;
    EXPECT_GT(p.matched, p.vertices * 8 / 10) << p.name;
  }
  EXPECT_TRUE(r.converged);
  EXPECT_LT(rot_err_deg, 0.1);
  EXPECT_LT(trans_err, 0.1);
  EXPECT_LT(r.rounds.back().rms_mm, 0.1 * r.rounds.front().rms_mm);
}

// Face only, the jaw open 11.5 deg: with pose the fit opens the jaw and predicts the mandible;
// the closed-jaw fit cannot. Measured: opening within 0.001 deg in 15 rounds, face 0.0012 mm
// from the scan, predicted mandible 0.004 mm RMS (closed jaw: 0.36 and 5.4 mm). Tolerances:
// opening 0.1 deg, face surface 0.01 mm.
TEST(MeshFit, FitsTheJawPoseFromAFaceScan) {
  const SculptorModel m = grid_model();
  const ModelParams truth = instance(true);
  const VerticesF v = evaluate(m, truth);
  const std::vector<ScanSurface> scans = {
      remeshed(m, v, "face", Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 4)};
  FitOptions fo;
  fo.lambda_shape = fo.lambda_trait = 1e-4;
  MeshFitOptions o;
  o.rigid = false;  // the scan is in the model frame; the face alone cannot place the skull
  const MeshFitResult closed = fit_to_surfaces(m, scans, fo, {}, o);
  o.pose = true;
  const MeshFitResult open = fit_to_surfaces(m, scans, fo, {}, o);
  const double opening = truth.jaw_rot.cast<double>().norm() * kDeg;
  const double fitted = open.fit.jaw_rot.norm() * kDeg;
  const double face_closed = closed.parts[0].model_to_scan_rms_mm, face_open = open.parts[0].model_to_scan_rms_mm;
  const double mand_closed = rms_over(m, "mandible", closed.fit.vertices, v);
  const double mand_open = rms_over(m, "mandible", open.fit.vertices, v);
  std::printf("opening %.3f deg, fitted %.3f deg (%zu rounds); face->scan %.4f (closed jaw %.4f) mm; "
              "mandible (predicted) vertex RMS %.4f (closed jaw %.4f) mm\n",
              opening, fitted, open.rounds.size(), face_open, face_closed, mand_open, mand_closed);
  EXPECT_NEAR(fitted, opening, 0.1);
  EXPECT_LT(face_open, 0.01);
  EXPECT_LT(face_open, 0.5 * face_closed);
  EXPECT_LT(mand_open, 0.5 * mand_closed);
}

TEST(MeshFit, BadInputThrows) {
  const SculptorModel m = grid_model();
  const VerticesF v = evaluate(m, instance(false));
  const ScanSurface face = remeshed(m, v, "face", Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 1);
  EXPECT_THROW(fit_to_surfaces(m, {}), InvalidArgument);
  ScanSurface bad = face;
  bad.part = "skull";
  EXPECT_THROW(fit_to_surfaces(m, {bad}), InvalidArgument);
  EXPECT_THROW(fit_to_surfaces(m, {face, face}), InvalidArgument);
  bad = face;
  bad.V(3, 1) = std::nan("");
  EXPECT_THROW(fit_to_surfaces(m, {bad}), InvalidArgument);
  bad = face;
  bad.F(0, 2) = static_cast<int>(bad.V.rows());
  EXPECT_THROW(fit_to_surfaces(m, {bad}), InvalidArgument);
  // Far from the model frame: no vertex has a match within max_distance_mm.
  bad = face;
  bad.V.col(0).array() += 500.0;
  EXPECT_THROW(fit_to_surfaces(m, {bad}), NumericalError);
  MeshFitOptions o;
  o.initial_rotation(0, 0) = 2.0;
  EXPECT_THROW(fit_to_surfaces(m, {face}, {}, {}, o), InvalidArgument);
  o = {};
  o.max_rounds = 0;
  EXPECT_THROW(fit_to_surfaces(m, {face}, {}, {}, o), InvalidArgument);
  io::LandmarkSet few;
  few.names = {"nobody"};
  few.points = Eigen::MatrixX3d::Zero(1, 3);
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  EXPECT_THROW(landmark_alignment(m, few, R, t), InvalidArgument);
}

}  // namespace sculptor
