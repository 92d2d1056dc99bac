#include "sculptor/learning/pose_learning.hpp"

#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>

#include "sculptor/core/error.hpp"

namespace sculptor::learning {
namespace {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;

struct ScanPose {
  Mat3 R;
  Vec3 J, t;
  Eigen::Matrix<double, 9, 1> f;  // vec(R - I), row-major
  Vec3 b;                         // t - (R - I) J: x' = M x + w b with M = I + w (R - I)
};

// Rigid motion (Kabsch): dst ~ R src + tau, as a 4 x 4 matrix. Eigen::umeyama would do, but
// GCC 12 reports a false -Warray-bounds inside its inlined AVX-512 loads (the family of GCC bug
// 105593) that no local pragma silences.
Eigen::Matrix4d rigid_fit(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst) {
  const Vec3 cs = src.rowwise().mean(), cd = dst.rowwise().mean();
  const Mat3 H = (src.colwise() - cs) * (dst.colwise() - cd).transpose();
  const Eigen::JacobiSVD<Mat3> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Mat3 R = svd.matrixV() * D * svd.matrixU().transpose();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = cd - R * cs;
  return T;
}

Vec3 vertex(const Eigen::VectorXd& x, Eigen::Index v) { return x.segment<3>(3 * v); }

// x'(w, P_v) of one face vertex in one scan.
Vec3 posed(const Vec3& x, double w, const Eigen::Matrix<double, 3, 9>& P, const ScanPose& s) {
  const Vec3 y = x + P * s.f;
  return y + w * ((s.R - Mat3::Identity()) * y + s.b);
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
  const ModelPart& mand = m.parts[static_cast<std::size_t>(m.find_part("mandible"))];
  const ModelPart& face = m.parts[static_cast<std::size_t>(m.find_part("face"))];
  const int S = static_cast<int>(scans.size()), V = m.num_vertices();

  // Jaw pose of every scan from its mandible (rigid), about the neutral condyle midpoint.
  std::vector<ScanPose> poses(static_cast<std::size_t>(S));
  PoseLearningReport rep;
  rep.scans = S;
  for (int s = 0; s < S; ++s) {
    const Eigen::VectorXd& x = templates[static_cast<std::size_t>(s)];
    const Eigen::VectorXd& y = scans[static_cast<std::size_t>(s)];
    Eigen::Matrix3Xd src(3, mand.num_vertices), dst(3, mand.num_vertices);
    for (int v = 0; v < mand.num_vertices; ++v) {
      src.col(v) = vertex(x, mand.first_vertex + v);
      dst.col(v) = vertex(y, mand.first_vertex + v);
    }
    const Eigen::Matrix4d T = rigid_fit(src, dst);
    ScanPose& p = poses[static_cast<std::size_t>(s)];
    p.R = T.topLeftCorner<3, 3>();
    Vec3 J = Vec3::Zero();
    for (Eigen::SparseMatrix<float, Eigen::RowMajor>::InnerIterator it(m.joint_regressor, kJawJoint); it; ++it)
      J += static_cast<double>(it.value()) * vertex(x, it.col());
    p.J = J;
    p.t = T.topRightCorner<3, 1>() - J + p.R * J;  // x' = R (x - J) + J + t
    const Mat3 D = p.R - Mat3::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) p.f(3 * r + c) = D(r, c);
    p.b = p.t - D * J;
    const Eigen::AngleAxisd aa(p.R);
    rep.jaw_rot.push_back(aa.angle() * aa.axis());
    rep.jaw_trans.push_back(p.t);
  }

  // Per face vertex state: w (jaw weight), P (3 x 9).
  const int nf = face.num_vertices;
  std::vector<double> w(static_cast<std::size_t>(nf)), w0(w.size());
  std::vector<Eigen::Matrix<double, 3, 9>> P(w.size(), Eigen::Matrix<double, 3, 9>::Zero());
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
      auto vertex_energy = [&](double wv, const Eigen::Matrix<double, 3, 9>& Pv) {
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
        const ScanPose& p = poses[s];
        const Vec3 x = vertex(templates[static_cast<std::size_t>(s)], g);
        const Mat3 M = Mat3::Identity() + w[v] * (p.R - Mat3::Identity());
        const Vec3 y = x + P[v] * p.f;
        Eigen::Matrix<double, 3, 28> Jac;
        for (int k = 0; k < 9; ++k) Jac.middleCols<3>(3 * k) = p.f(k) * M;  // d x' / d vec(P)
        Jac.col(27) = (p.R - Mat3::Identity()) * y + p.b;                    // d x' / d w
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
        Eigen::Matrix<double, 3, 9> Pn = P[v] + Eigen::Map<const Eigen::Matrix<double, 3, 9>>(step.data());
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
