#include "sculptor/learning/pose_learning.hpp"

#include <spdlog/spdlog.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/model/lbs.hpp"

namespace sculptor::learning {
namespace {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;

Vec3 vertex(const Eigen::VectorXd& x, Eigen::Index v) { return x.segment<3>(3 * v); }

// x'(w, P_v) of one face vertex in one scan (lbs.hpp).
Vec3 posed(const Vec3& x, double w, const PoseCorrectives& P, const JawPose& s) {
  return skin_vertex(s, corrected_vertex(x, P, s.f), w);
}

}  // namespace

void PoseLearningOptions::validate() const {
  SCULPTOR_CHECK(max_iterations >= 1, InvalidArgument, "PoseLearningOptions.max_iterations is {}, expected >= 1",
                 max_iterations);
  SCULPTOR_CHECK(lambda_weights >= 0 && lambda_correctives > 0, InvalidArgument,
                 "PoseLearningOptions: lambda_weights {} must be >= 0 and lambda_correctives {} > 0",
                 lambda_weights, lambda_correctives);
  SCULPTOR_CHECK(tolerance >= 0, InvalidArgument, "PoseLearningOptions.tolerance is {}, expected >= 0", tolerance);
}

PoseLearningReport learn_skinning_and_correctives(SculptorModel& m, const RegisteredDataset& data,
                                                  const PoseLearningOptions& o) {
  SCULPTOR_CHECK(!data.posed.empty(), InvalidArgument,
                 "learn_skinning_and_correctives: the dataset has no jaw-open scans (DIR/<subject>/open/)");
  SCULPTOR_CHECK(m.num_vertices() == data.num_vertices(), InvalidArgument,
                 "learn_skinning_and_correctives: the model has {} vertices, the dataset {}", m.num_vertices(),
                 data.num_vertices());
  std::vector<Eigen::VectorXd> templates, scans;
  for (const PosedScan& p : data.posed) {
    templates.push_back(data.post.row(p.subject).transpose());
    scans.push_back(p.vertices);
  }
  return learn_skinning_and_correctives(m, templates, scans, o);
}

PoseLearningReport learn_skinning_and_correctives(SculptorModel& m, const std::vector<Eigen::VectorXd>& templates,
                                                  const std::vector<Eigen::VectorXd>& scans,
                                                  const PoseLearningOptions& o) {
  o.validate();
  SCULPTOR_CHECK(!scans.empty() && templates.size() == scans.size(), InvalidArgument,
                 "learn_skinning_and_correctives: {} templates for {} scans", templates.size(), scans.size());
  for (std::size_t s = 0; s < scans.size(); ++s)
    SCULPTOR_CHECK(scans[s].size() == 3 * m.num_vertices() && templates[s].size() == scans[s].size(), InvalidArgument,
                   "learn_skinning_and_correctives: scan {} has {} values, its template {}, the model {} vertices", s,
                   scans[s].size(), templates[s].size(), m.num_vertices());
  const ModelPart& face = m.parts[static_cast<std::size_t>(m.find_part("face"))];
  const int S = static_cast<int>(scans.size()), V = m.num_vertices();

  // Jaw pose of every scan from its mandible (rigid), about the neutral condyle midpoint.
  std::vector<JawPose> poses;
  PoseLearningReport rep;
  rep.scans = S;
  for (int s = 0; s < S; ++s) {
    const auto i = static_cast<std::size_t>(s);
    poses.push_back(mandible_jaw_pose(m, templates[i], scans[i]));
    rep.jaw_rot.push_back(axis_angle_from_rotation(poses.back().R));
    rep.jaw_trans.push_back(poses.back().t);
  }

  // Per face vertex state: w (jaw weight), P (3 x 9).
  const int nf = face.num_vertices;
  std::vector<double> w(static_cast<std::size_t>(nf)), w0(w.size());
  std::vector<PoseCorrectives> P(w.size(), PoseCorrectives::Zero());
  for (int v = 0; v < nf; ++v) w[v] = w0[v] = m.lbs_weights(face.first_vertex + v, kJawJoint);

  auto energy = [&](double& rms) {
    double data_term = 0, reg = 0;
#pragma omp parallel for reduction(+ : data_term, reg) schedule(static)
    for (int v = 0; v < nf; ++v) {
      const Eigen::Index g = face.first_vertex + v;
      for (int s = 0; s < S; ++s) {
        const Vec3 x = vertex(templates[static_cast<std::size_t>(s)], g);
        data_term += (posed(x, w[v], P[v], poses[s]) - vertex(scans[static_cast<std::size_t>(s)], g)).squaredNorm();
      }
      reg += o.lambda_weights * (w[v] - w0[v]) * (w[v] - w0[v]) + o.lambda_correctives * P[v].squaredNorm();
    }
    rms = std::sqrt(data_term / S / nf);
    return data_term / S + reg;
  };
  double rms = 0;
  rep.energy.push_back(energy(rms));
  rep.face_rms_mm.push_back(rms);
  spdlog::info("pose learning: {} jaw-open scans, iteration 0: E = {:.6g}, face RMS {:.4f} mm", S,
               rep.energy.back(), rms);

  for (int it = 1; it <= o.max_iterations; ++it) {
#pragma omp parallel for schedule(static)
    for (int v = 0; v < nf; ++v) {
      const Eigen::Index g = face.first_vertex + v;
      // One Levenberg-Marquardt step on (vec P_v, w_v): x' is bilinear in them, so the joint
      // step converges where alternating w and P zig-zags (they pull along similar directions).
      auto vertex_energy = [&](double wv, const PoseCorrectives& Pv) {
        double e = 0;
        for (int s = 0; s < S; ++s) {
          const Vec3 x = vertex(templates[static_cast<std::size_t>(s)], g);
          e += (posed(x, wv, Pv, poses[s]) - vertex(scans[static_cast<std::size_t>(s)], g)).squaredNorm() / S;
        }
        return e + o.lambda_weights * (wv - w0[v]) * (wv - w0[v]) + o.lambda_correctives * Pv.squaredNorm();
      };
      Eigen::Matrix<double, 28, 28> A = Eigen::Matrix<double, 28, 28>::Zero();
      Eigen::Matrix<double, 28, 1> grad = Eigen::Matrix<double, 28, 1>::Zero();  // -dE/dp / 2
      for (int s = 0; s < S; ++s) {
        const JawPose& p = poses[s];
        const Vec3 x = vertex(templates[static_cast<std::size_t>(s)], g);
        const Mat3 M = skin_jacobian(p, w[v]);
        const Vec3 u = corrected_vertex(x, P[v], p.f);
        Eigen::Matrix<double, 3, 28> Jac;
        Jac.leftCols<27>() = skin_corrective_jacobian(p, M);  // d x' / d vec(P)
        Jac.col(27) = jaw_displacement(p, u);                 // d x' / d w
        const Vec3 r = vertex(scans[static_cast<std::size_t>(s)], g) - posed(x, w[v], P[v], p);
        A += Jac.transpose() * Jac / S;
        grad += Jac.transpose() * r / S;
      }
      A.diagonal().head<27>().array() += o.lambda_correctives;
      A(27, 27) += o.lambda_weights;
      grad.head<27>() -= o.lambda_correctives * Eigen::Map<const Eigen::Matrix<double, 27, 1>>(P[v].data());
      grad(27) -= o.lambda_weights * (w[v] - w0[v]);
      const double e0 = vertex_energy(w[v], P[v]);
      double damping = 1e-9 * A.diagonal().maxCoeff();
      for (int attempt = 0; attempt < 8; ++attempt, damping *= 10) {
        Eigen::Matrix<double, 28, 28> Ad = A;
        Ad.diagonal().array() += damping;
        const Eigen::Matrix<double, 28, 1> step = Ad.ldlt().solve(grad);
        PoseCorrectives Pn = P[v] + Eigen::Map<const PoseCorrectives>(step.data());
        const double wn = std::clamp(w[v] + step(27), 0.0, 1.0);
        if (vertex_energy(wn, Pn) <= e0) {
          P[v] = Pn;
          w[v] = wn;
          break;
        }
      }
    }
    rep.energy.push_back(energy(rms));
    rep.face_rms_mm.push_back(rms);
    spdlog::info("pose learning: iteration {}: E = {:.6g}, face RMS {:.4f} mm", it, rep.energy.back(), rms);
    const double prev = rep.energy[rep.energy.size() - 2];
    if (prev - rep.energy.back() <= o.tolerance * prev) break;
  }

  for (int v = 0; v < nf; ++v) {
    const Eigen::Index g = face.first_vertex + v;
    m.lbs_weights(g, kJawJoint) = static_cast<float>(w[v]);
    m.lbs_weights(g, kRootJoint) = static_cast<float>(1.0 - w[v]);
  }
  if (m.posedirs.rows() != 3 * V || m.posedirs.cols() != kNumPoseFeatures) m.posedirs.setZero(3 * V, kNumPoseFeatures);
  for (int v = 0; v < nf; ++v)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < kNumPoseFeatures; ++k)
        m.posedirs(3 * (face.first_vertex + v) + c, k) = static_cast<float>(P[v](c, k));
  m.posedirs_learned = true;
  return rep;
}

}  // namespace sculptor::learning
