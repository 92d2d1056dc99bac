#include "sculptor/learning/joint_pose_learning.hpp"

#include <LBFGSB.h>
#include <omp.h>
#include <spdlog/spdlog.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/learning/pose_learning.hpp"
#include "sculptor/model/lbs.hpp"

namespace sculptor::learning {
namespace {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using Mat39 = Eigen::Matrix<double, 3, 9, Eigen::RowMajor>;  // P_v: row = coordinate, col = feature

// The posed skull (mandible + maxilla, closed meshes) of one scan: exact inside test and closest
// point (core/triangle_bvh.hpp), and the model's ids of its vertices.
struct PosedSkull {
  TriangleBvh bvh;
  const Eigen::MatrixX3i& F;    // its triangles
  const std::vector<int>& ids;  // BVH vertex -> model vertex
};

// A face vertex inside the skull, or (margin m > 0) outside but nearer than m: h = m - s, s the
// signed distance to the skull (negative inside), b = the closest skull point.
struct Contact {
  double h = 0;
  Vec3 dh;              // dh / d(face vertex); dh / d(skull vertex i) = -bary_i dh
  Eigen::Vector3i bone;  // model ids of the closest triangle's vertices
  Vec3 bary;
};

bool contact(const PosedSkull& skull, const Vec3& q, double margin, Contact& c) {
  const bool in = skull.bvh.inside(q);
  if (!in && margin <= 0) return false;
  const TriangleBvh::Closest cp =
      skull.bvh.closest_point(q, in ? std::numeric_limits<double>::infinity() : margin);
  if (cp.face < 0) return false;
  c.h = margin + (in ? cp.distance : -cp.distance);
  if (c.h <= 0) return false;
  const Vec3 dir = cp.distance > 1e-12 ? Vec3((q - cp.point) / cp.distance) : Vec3::Zero();
  c.dh = in ? dir : Vec3(-dir);
  c.bary = cp.bary;
  for (int i = 0; i < 3; ++i) c.bone(i) = skull.ids[static_cast<std::size_t>(skull.F(cp.face, i))];
  return true;
}

// Everything one evaluation of E_F needs.
class JointProblem {
 public:
  JointProblem(const SculptorModel& m, const std::vector<Eigen::VectorXd>& scans,
               const JointPoseOptions& o)
      : m_(m), scans_(scans), o_(o) {
    V_ = m.num_vertices();
    S_ = static_cast<int>(scans.size());
    const ModelPart& face = m.parts[static_cast<std::size_t>(m.find_part("face"))];
    face0_ = face.first_vertex;
    nf_ = face.num_vertices;
    ks_ = m.num_shape();
    kt_ = m.num_trait();
    k_ = ks_ + kt_;
    mean_ = Eigen::Map<const Eigen::VectorXf>(m.v_template.data(), 3 * V_).cast<double>();
    B_.resize(3 * V_, k_);
    B_ << m.shapedirs.cast<double>(), m.traitdirs.cast<double>();
    w_.resize(V_);
    for (int v = 0; v < V_; ++v) w_(v) = m.lbs_weights(v, kJawJoint);
    w_prior_ = w_.segment(face0_, nf_);
    P_fixed_ = m.posedirs.rows() == 3 * V_ ? Eigen::MatrixXd(m.posedirs.cast<double>())
                                           : Eigen::MatrixXd::Zero(3 * V_, kNumPoseFeatures);
    const auto& Jr = m.joint_regressor;
    for (Eigen::SparseMatrix<float, Eigen::RowMajor>::InnerIterator it(Jr, kJawJoint); it; ++it)
      joint_.emplace_back(static_cast<int>(it.col()), static_cast<double>(it.value()));
    observed_.assign(static_cast<std::size_t>(V_), o.data_parts.empty() ? 1 : 0);
    for (const std::string& name : o.data_parts) {
      const int p = m.find_part(name);
      SCULPTOR_CHECK(p >= 0, InvalidArgument,
                     "JointPoseOptions.data_parts: the model has no part '{}'", name);
      const ModelPart& part = m.parts[static_cast<std::size_t>(p)];
      std::fill_n(observed_.begin() + part.first_vertex, part.num_vertices, 1);
    }
    n_obs_ = static_cast<double>(std::count(observed_.begin(), observed_.end(), 1));
    // Vertices an evaluation visits: the data term's and the joint's, or all (E_col pairs).
    std::vector<char> active = observed_;
    for (const auto& jv : joint_) active[static_cast<std::size_t>(jv.first)] = 1;
    if (o.lambda_collision > 0) std::fill(active.begin(), active.end(), 1);
    for (int v = 0; v < V_; ++v)
      if (active[static_cast<std::size_t>(v)]) active_.push_back(v);
    for (const char* name : {"mandible", "maxilla"}) {
      const int p = m.find_part(name);
      SCULPTOR_CHECK(p >= 0, InvalidArgument, "learn_pose_jointly: the model has no part '{}'",
                     name);
      const ModelPart& part = m.parts[static_cast<std::size_t>(p)];
      bone_parts_.push_back(&part);
    }
    mandible_observed_ = !o.data_parts.empty() ? std::find(o.data_parts.begin(), o.data_parts.end(),
                                                           "mandible") != o.data_parts.end()
                                               : true;
    // The skull's triangles in one index space (mandible then maxilla) for the inside test.
    int tris = 0;
    for (const ModelPart* part : bone_parts_) tris += static_cast<int>(part->faces.rows());
    bone_F_.resize(tris, 3);
    tris = 0;
    for (const ModelPart* part : bone_parts_) {
      bone_F_.middleRows(tris, part->faces.rows()) =
          part->faces.array() + static_cast<int>(bone_ids_.size());
      for (int v = 0; v < part->num_vertices; ++v) bone_ids_.push_back(part->first_vertex + v);
      tris += static_cast<int>(part->faces.rows());
    }
    candidates_.resize(static_cast<std::size_t>(S_));
    skulls_.resize(static_cast<std::size_t>(S_));
    basis_sq_ = Eigen::VectorXd::Zero(k_);
    for (int v = 0; v < V_; ++v)
      if (observed_[static_cast<std::size_t>(v)])
        basis_sq_ += B_.middleRows<3>(3 * v).colwise().squaredNorm().transpose();
  }

  int num_variables() const { return 28 * nf_ + S_ * (k_ + 6); }
  int scan_offset(int s) const { return 28 * nf_ + s * (k_ + 6); }

  // Initial x: W and P from the model, beta = gamma = 0, theta from the mandible when observed.
  Eigen::VectorXd initial() const {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(num_variables());
    x.head(nf_) = w_prior_;
    for (int v = 0; v < nf_; ++v)
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < 9; ++k) x(nf_ + 27 * v + 9 * c + k) = P_fixed_(3 * (face0_ + v) + c, k);
    if (mandible_observed_) {
      for (int s = 0; s < S_; ++s) {
        const JawPose p = mandible_jaw_pose(m_, mean_, scans_[static_cast<std::size_t>(s)]);
        x.segment<3>(scan_offset(s) + k_) = axis_angle_from_rotation(p.R);
        x.segment<3>(scan_offset(s) + k_ + 3) = p.t;
      }
    }
    return x;
  }

  // Template X_s = T + B c_s and posed vertices y_s at x: every vertex, or (full = false) only
  // the active ones (the others are left as they are). Returns the scan's jaw pose.
  JawPose pose_scan(const Eigen::VectorXd& x, int s, Eigen::VectorXd& X, Eigen::VectorXd& y,
                 bool full = true, bool parallel = true) const {
    const int off = scan_offset(s);
    const Eigen::VectorXd c = x.segment(off, k_);
    if (full) {
      X = mean_ + B_ * c;
    } else {
      X.resize(3 * V_);
      const int n = static_cast<int>(active_.size());
#pragma omp parallel for schedule(static) if (parallel)
      for (int i = 0; i < n; ++i) {
        const int v = active_[static_cast<std::size_t>(i)];
        X.segment<3>(3 * v) = mean_.segment<3>(3 * v) + B_.middleRows<3>(3 * v) * c;
      }
    }
    const JawPose p =
        jaw_pose(x.segment<3>(off + k_), jaw_joint(m_, X), x.segment<3>(off + k_ + 3));
    y.resize(3 * V_);
    const int n = full ? V_ : static_cast<int>(active_.size());
#pragma omp parallel for schedule(static) if (parallel)
    for (int i = 0; i < n; ++i) {
      const int v = full ? i : active_[static_cast<std::size_t>(i)];
      double wv;
      Vec3 u;
      vertex_state(x, X, v, p.f, wv, u);
      y.segment<3>(3 * v) = skin_vertex(p, u, wv);
    }
    return p;
  }

  // E_vert and E_col of scan s, gradient added into *g.
  void scan_energy(const Eigen::VectorXd& x, int s, Eigen::VectorXd& X, Eigen::VectorXd& y,
                   Eigen::VectorXd& gy, Eigen::VectorXd& gX, EnergyTerms& e,
                   Eigen::VectorXd* g) const {
    const double sv = 1.0 / (S_ * n_obs_);
    const Eigen::VectorXd& z = scans_[static_cast<std::size_t>(s)];
    const JawPose p = pose_scan(x, s, X, y, /*full=*/false, /*parallel=*/false);
    const int off = scan_offset(s);
    for (const int v : active_) {
      if (!observed_[static_cast<std::size_t>(v)]) {
        gy.segment<3>(3 * v).setZero();
        continue;
      }
      const Vec3 d = y.segment<3>(3 * v) - z.segment<3>(3 * v);
      e.vert += d.squaredNorm() * sv;
      gy.segment<3>(3 * v) = 2 * sv * d;
    }
    const std::vector<int>& cand = candidates_[static_cast<std::size_t>(s)];
    if (o_.lambda_collision > 0 && !cand.empty()) {
      // The round's hierarchy of this scan's skull, refitted to the skull at x (rebuilding it
      // at every evaluation cost about 60 ms per scan at full size).
      PosedSkull& skull = *skulls_[static_cast<std::size_t>(s)];
      skull.bvh.refit(skull_vertices(y));
      Contact c;
      for (const int v : cand) {
        if (!contact(skull, y.segment<3>(3 * v), o_.collision_margin_mm, c)) continue;
        e.collision += o_.lambda_collision * sv * c.h * c.h;
        const Vec3 gf = 2 * o_.lambda_collision * sv * c.h * c.dh;
        gy.segment<3>(3 * v) += gf;
        for (int i = 0; i < 3; ++i) gy.segment<3>(3 * c.bone(i)) -= c.bary(i) * gf;
      }
    }
    if (!g) return;
    // Back-propagation through u = X + P f, y = u + w (A (u - J) + t) (lbs.hpp).
    Mat3 gA = Mat3::Zero();
    Vec3 gJ = Vec3::Zero(), gt = Vec3::Zero();
    for (const int v : active_) {
      double wv;
      Vec3 u;
      vertex_state(x, X, v, p.f, wv, u);
      const Vec3 gyv = gy.segment<3>(3 * v);
      const Vec3 gu = skin_vertex_backward(p, u, wv, gyv, gA, gJ, gt);
      const int fv = v - face0_;
      PoseFeature gf;
      if (fv >= 0 && fv < nf_) {
        (*g)(fv) += gyv.dot(jaw_displacement(p, u));
        Eigen::Map<Mat39> gP(g->data() + nf_ + 27 * fv);
        gP += gu * p.f.transpose();
        gf = Eigen::Map<const Mat39>(x.data() + nf_ + 27 * fv).transpose() * gu;
      } else {
        gf = P_fixed_.middleRows<3>(3 * v).transpose() * gu;
      }
      add_feature_gradient(gf, gA);
      gX.segment<3>(3 * v) = gu;
    }
    for (const auto& [v, wt] : joint_) gX.segment<3>(3 * v) += wt * gJ;
    Eigen::VectorXd gc = Eigen::VectorXd::Zero(k_);
    for (const int v : active_)
      gc.noalias() += B_.middleRows<3>(3 * v).transpose() * gX.segment<3>(3 * v);
    g->segment(off, k_) += gc;
    g->segment<3>(off + k_) +=
        rotation_gradient(jaw_pose_derivatives(x.segment<3>(off + k_), p), gA);
    g->segment<3>(off + k_ + 3) += gt;
  }

  // E_F at x; gradient into *g when given.
  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd* g, EnergyTerms* terms) const {
    EnergyTerms e;
    if (g) g->setZero(x.size());
    // One parallel region over the scans (the vertex loops inside are serial: per-scan parallel
    // regions cost more than they gain on a loaded machine). Per-thread sums are added in thread
    // order, so a fixed thread count gives the same result every time.
    const int threads = std::max(1, std::min(omp_get_max_threads(), S_));
    std::vector<EnergyTerms> el(static_cast<std::size_t>(threads));
    std::vector<Eigen::VectorXd> gl(static_cast<std::size_t>(threads));
#pragma omp parallel num_threads(threads)
    {
      const auto me = static_cast<std::size_t>(omp_get_thread_num());
      if (g) gl[me].setZero(x.size());
      Eigen::VectorXd X, y, gy(3 * V_), gX(3 * V_);
#pragma omp for schedule(static)
      for (int s = 0; s < S_; ++s) scan_energy(x, s, X, y, gy, gX, el[me], g ? &gl[me] : nullptr);
    }
    for (int t = 0; t < threads; ++t) {
      e.vert += el[static_cast<std::size_t>(t)].vert;
      e.collision += el[static_cast<std::size_t>(t)].collision;
      if (g) *g += gl[static_cast<std::size_t>(t)];
    }
    // Priors.
    for (int s = 0; s < S_; ++s) {
      const int off = scan_offset(s);
      e.shape += o_.lambda_shape / S_ * x.segment(off, ks_).squaredNorm();
      e.trait += o_.lambda_trait / S_ * x.segment(off + ks_, kt_).squaredNorm();
      if (g) {
        g->segment(off, ks_) += 2 * o_.lambda_shape / S_ * x.segment(off, ks_);
        g->segment(off + ks_, kt_) += 2 * o_.lambda_trait / S_ * x.segment(off + ks_, kt_);
      }
    }
    e.weights = o_.lambda_weights / n_obs_ * (x.head(nf_) - w_prior_).squaredNorm();
    e.correctives = o_.lambda_correctives / n_obs_ * x.segment(nf_, 27 * nf_).squaredNorm();
    if (g) {
      g->head(nf_) += 2 * o_.lambda_weights / n_obs_ * (x.head(nf_) - w_prior_);
      g->segment(nf_, 27 * nf_) += 2 * o_.lambda_correctives / n_obs_ * x.segment(nf_, 27 * nf_);
    }
    if (terms) *terms = e;
    return e.total();
  }

  // Face vertices E_col tests in each scan: those within collision_search_mm of the posed skull
  // at x (found again before every round; the inside test itself runs at every evaluation).
  void refresh_candidates(const Eigen::VectorXd& x) {
#pragma omp parallel for schedule(static)
    for (int s = 0; s < S_; ++s) {
      Eigen::VectorXd X, y;
      pose_scan(x, s, X, y, /*full=*/true, /*parallel=*/false);
      candidates_[static_cast<std::size_t>(s)] = near_skull(y);
      skulls_[static_cast<std::size_t>(s)].emplace(posed_skull(y));
    }
  }

  // The skull of the posed vertices y (3V).
  PosedSkull posed_skull(const Eigen::VectorXd& y) const {
    return PosedSkull{TriangleBvh(skull_vertices(y), bone_F_), bone_F_, bone_ids_};
  }
  Eigen::MatrixX3d skull_vertices(const Eigen::VectorXd& y) const {
    Eigen::MatrixX3d V(static_cast<Eigen::Index>(bone_ids_.size()), 3);
    for (std::size_t i = 0; i < bone_ids_.size(); ++i)
      V.row(static_cast<Eigen::Index>(i)) = y.segment<3>(3 * bone_ids_[i]).transpose();
    return V;
  }

  std::vector<int> near_skull(const Eigen::VectorXd& y) const {
    const PosedSkull skull = posed_skull(y);
    std::vector<int> out;
    for (int v = face0_; v < face0_ + nf_; ++v)
      if (skull.bvh.closest_point(y.segment<3>(3 * v), o_.collision_search_mm).face >= 0)
        out.push_back(v);
    return out;
  }

  // Face vertices of y inside the skull (exact test), among the candidates of `cand`.
  Penetration penetration(const Eigen::VectorXd& y, const std::vector<int>& cand) const {
    Penetration p;
    const PosedSkull skull = posed_skull(y);
    Contact c;
    for (const int v : cand) {
      if (!contact(skull, y.segment<3>(3 * v), 0.0, c)) continue;
      ++p.count;
      p.sum_squared_depth_mm2 += c.h * c.h;
      p.max_depth_mm = std::max(p.max_depth_mm, c.h);
    }
    return p;
  }

  // Jacobi (Gauss-Newton diagonal) scale of every variable at x: the optimiser sees
  // x_i / scale_i, whose curvatures are then near 1 (P entries, w, beta, theta differ by
  // orders of magnitude otherwise).
  Eigen::VectorXd scales(const Eigen::VectorXd& x) const {
    Eigen::VectorXd d = Eigen::VectorXd::Zero(x.size());
    const double sv = 1.0 / (S_ * n_obs_);
    Eigen::VectorXd X, y;
    for (int s = 0; s < S_; ++s) {
      const JawPose p = pose_scan(x, s, X, y);
      const int off = scan_offset(s);
      Vec3 dr = Vec3::Zero();
      double dt = 0;
      for (int v = 0; v < V_; ++v) {
        if (!observed_[static_cast<std::size_t>(v)]) continue;
        double wv;
        Vec3 u;
        vertex_state(x, X, v, p.f, wv, u);
        dt += 2 * sv * wv * wv;
        for (int i = 0; i < 3; ++i)
          dr(i) += 2 * sv * wv * wv * Vec3::Unit(i).cross(u - p.J).squaredNorm();
        const int fv = v - face0_;
        if (fv >= 0 && fv < nf_) {
          d(fv) += 2 * sv * jaw_displacement(p, u).squaredNorm();
          for (int c = 0; c < 3; ++c)
            d.segment<9>(nf_ + 27 * fv + 9 * c) += 2 * sv * p.f.cwiseAbs2();
        }
      }
      for (int j = 0; j < k_; ++j)
        d(off + j) = 2 * sv * basis_sq_(j) + 2 * (j < ks_ ? o_.lambda_shape : o_.lambda_trait) / S_;
      d.segment<3>(off + k_) = dr;
      d.segment<3>(off + k_ + 3).setConstant(dt);
    }
    d.head(nf_).array() += 2 * o_.lambda_weights / n_obs_;
    d.segment(nf_, 27 * nf_).array() += 2 * o_.lambda_correctives / n_obs_;
    const double floor = 1e-12 * std::max(d.maxCoeff(), 1e-300);
    return d.cwiseMax(floor).cwiseSqrt().cwiseInverse();
  }

  // F = 2/(S n) sum_s f_s f_s^T + 2 lambda_P / n: the Gauss-Newton block of one face vertex's
  // correctives of one coordinate (the factor (I + w A) left out).
  Eigen::Matrix<double, 9, 9> pose_feature_gram(const Eigen::VectorXd& x) const {
    Eigen::Matrix<double, 9, 9> F =
        Eigen::Matrix<double, 9, 9>::Identity() * (2 * o_.lambda_correctives / n_obs_);
    for (int s = 0; s < S_; ++s) {
      const PoseFeature f = pose_feature(rodrigues(x.segment<3>(scan_offset(s) + k_)));
      F += 2.0 / (S_ * n_obs_) * f * f.transpose();
    }
    return F;
  }

  // 1/sqrt(1 + lambda_col) for face vertices E_col acts on in some scan at x, else 1.
  Eigen::VectorXd collision_factors(const Eigen::VectorXd& x) const {
    Eigen::VectorXd out = Eigen::VectorXd::Ones(nf_);
    if (o_.lambda_collision <= 0) return out;
    Eigen::VectorXd X, y;
    for (int s = 0; s < S_; ++s) {
      pose_scan(x, s, X, y);
      const PosedSkull skull = posed_skull(y);
      Contact c;
      for (const int v : candidates_[static_cast<std::size_t>(s)])
        if (contact(skull, y.segment<3>(3 * v), o_.collision_margin_mm, c))
          out(v - face0_) = 1.0 / std::sqrt(1.0 + o_.lambda_collision);
    }
    return out;
  }

  int num_face() const {
    return nf_;
  }
  bool mandible_observed() const {
    return mandible_observed_;
  }
  int face0() const {
    return face0_;
  }
  int num_coeffs() const {
    return k_;
  }
  int num_shape() const {
    return ks_;
  }
  const std::vector<int>& candidates(int s) const {
    return candidates_[static_cast<std::size_t>(s)];
  }

 private:
  // Jaw weight and u = X + P f of vertex v.
  void vertex_state(const Eigen::VectorXd& x, const Eigen::VectorXd& X, int v, const PoseFeature& f,
                    double& wv, Vec3& u) const {
    const int fv = v - face0_;
    if (fv >= 0 && fv < nf_) {
      wv = x(fv);
      u = corrected_vertex(X.segment<3>(3 * v), Eigen::Map<const Mat39>(x.data() + nf_ + 27 * fv),
                           f);
    } else {
      wv = w_(v);
      u = corrected_vertex(X.segment<3>(3 * v), P_fixed_.middleRows<3>(3 * v), f);
    }
  }

  const SculptorModel& m_;
  const std::vector<Eigen::VectorXd>& scans_;
  const JointPoseOptions& o_;
  int V_ = 0, S_ = 0, face0_ = 0, nf_ = 0, ks_ = 0, kt_ = 0, k_ = 0;
  Eigen::VectorXd mean_, w_, w_prior_, basis_sq_;
  Eigen::MatrixXd B_, P_fixed_;
  std::vector<std::pair<int, double>> joint_;
  std::vector<char> observed_;
  std::vector<int> active_;
  double n_obs_ = 0;
  std::vector<const ModelPart*> bone_parts_;
  bool mandible_observed_ = true;
  Eigen::MatrixX3i bone_F_;             // skull triangles, indices into bone_ids_
  std::vector<int> bone_ids_;           // skull vertex -> model vertex
  std::vector<std::vector<int>> candidates_;  // per scan: face vertices E_col tests
  // Per scan: the skull hierarchy of the round (built with the candidates, refitted at every
  // evaluation; each scan is evaluated by one thread at a time).
  mutable std::vector<std::optional<PosedSkull>> skulls_;
};

// The change of variables the optimiser sees (a preconditioner): every variable divided by its
// Jacobi scale, except the correctives, whose 9 entries per vertex and coordinate are coupled by
// the scans' pose features: there x_P = C z with C = L^-T, F = L L^T the Gauss-Newton block
// 2/(S n) sum_s f_s f_s^T + 2 lambda_P / n (the same for every face vertex), so that the
// optimiser's curvature is near 1 in every direction.
struct Preconditioner {
  Eigen::VectorXd scale;  // diagonal part (P entries unused)
  Eigen::Matrix<double, 9, 9> C = Eigen::Matrix<double, 9, 9>::Identity(),
                              Cinv = Eigen::Matrix<double, 9, 9>::Identity();
  int p0 = 0, np = 0;  // P entries: [p0, p0 + 27 np)
  Eigen::VectorXd
      vertex_factor;  // per face vertex: 1, or 1/sqrt(1 + lambda_col) where E_col is active
  Eigen::VectorXd to_x(const Eigen::VectorXd& z) const {
    Eigen::VectorXd x = z.cwiseProduct(scale);
    for (int b = 0; b < 3 * np; ++b)
      x.segment<9>(p0 + 9 * b) = vertex_factor(b / 3) * (C * z.segment<9>(p0 + 9 * b));
    return x;
  }
  Eigen::VectorXd to_z(const Eigen::VectorXd& x) const {
    Eigen::VectorXd z = x.cwiseQuotient(scale);
    for (int b = 0; b < 3 * np; ++b)
      z.segment<9>(p0 + 9 * b) = (Cinv * x.segment<9>(p0 + 9 * b)) / vertex_factor(b / 3);
    return z;
  }
  Eigen::VectorXd gradient_z(const Eigen::VectorXd& gx) const {  // g_z = T^T g_x
    Eigen::VectorXd gz = gx.cwiseProduct(scale);
    for (int b = 0; b < 3 * np; ++b)
      gz.segment<9>(p0 + 9 * b) =
          vertex_factor(b / 3) * (C.transpose() * gx.segment<9>(p0 + 9 * b));
    return gz;
  }
};

// The functor LBFGS++ minimises, in z; remembers the best point seen (a line search that gives
// up leaves its last trial point in z).
struct ScaledEnergy {
  const JointProblem& problem;
  const Preconditioner& pre;
  Eigen::VectorXd best_x;
  double best_f = std::numeric_limits<double>::infinity();
  int evaluations = 0;
  double operator()(const Eigen::VectorXd& z, Eigen::VectorXd& gz) {
    const Eigen::VectorXd x = pre.to_x(z);
    Eigen::VectorXd gx;
    const double f = problem.evaluate(x, &gx, nullptr);
    gz = pre.gradient_z(gx);
    ++evaluations;
    if (std::isfinite(f) && f < best_f) {
      best_f = f;
      best_x = x;
    }
    return f;
  }
};

}  // namespace

void JointPoseOptions::validate() const {
  SCULPTOR_CHECK(
      lambda_collision >= 0 && lambda_shape >= 0 && lambda_trait >= 0 && lambda_weights >= 0 &&
          lambda_correctives > 0,
      InvalidArgument,
      "JointPoseOptions: lambdas must be >= 0 (collision {}, shape {}, trait {}, weights {}) and "
      "lambda_correctives {} > 0",
      lambda_collision, lambda_shape, lambda_trait, lambda_weights, lambda_correctives);
  SCULPTOR_CHECK(
      collision_search_mm > 0 && collision_margin_mm >= 0, InvalidArgument,
      "JointPoseOptions: collision_search_mm {} must be > 0, collision_margin_mm {} >= 0",
      collision_search_mm, collision_margin_mm);
  SCULPTOR_CHECK(max_rounds >= 1 && lbfgs_iterations >= 1 && lbfgs_memory >= 1 && tolerance >= 0,
                 InvalidArgument,
                 "JointPoseOptions: max_rounds {}, lbfgs_iterations {}, lbfgs_memory {} must be >= "
                 "1, tolerance {} >= 0",
                 max_rounds, lbfgs_iterations, lbfgs_memory, tolerance);
  SCULPTOR_CHECK(data_parts.empty() ||
                     std::find(data_parts.begin(), data_parts.end(), "face") != data_parts.end(),
                 InvalidArgument,
                 "JointPoseOptions.data_parts must contain \"face\" (E_F fits faces)");
}

Eigen::VectorXd unpose_scan(const SculptorModel& m, const Eigen::VectorXd& y,
                            const Eigen::Vector3d& jaw_rot, const Eigen::Vector3d& jaw_trans) {
  const int V = m.num_vertices();
  SCULPTOR_CHECK(y.size() == 3 * V && y.allFinite(), InvalidArgument,
                 "unpose_scan: {} values (finite: {}) for a model of {} vertices", y.size(),
                 y.allFinite(), V);
  const bool has_p = m.posedirs.rows() == 3 * V;
  // The joint's vertices (the condyles) follow the jaw rigidly and the regressor's weights sum
  // to 1, so their posed mean is J + t.
  Vec3 J = -jaw_trans;
  double sum = 0;
  for (Eigen::SparseMatrix<float, Eigen::RowMajor>::InnerIterator it(m.joint_regressor, kJawJoint);
       it; ++it) {
    J += static_cast<double>(it.value()) * y.segment<3>(3 * it.col());
    sum += it.value();
  }
  SCULPTOR_CHECK(std::abs(sum - 1.0) < 1e-4, InvalidArgument,
                 "unpose_scan: the jaw joint's weights sum to {}, expected 1", sum);
  const JawPose p = jaw_pose(jaw_rot, J, jaw_trans);
  Eigen::VectorXd X(3 * V);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < V; ++v) {
    const Vec3 u = unskin_vertex(p, y.segment<3>(3 * v), m.lbs_weights(v, kJawJoint));
    X.segment<3>(3 * v) =
        has_p ? Vec3(u - m.posedirs.middleRows<3>(3 * v).cast<double>() * p.f) : u;
  }
  return X;
}

Penetration face_penetration(const SculptorModel& model, const Eigen::VectorXd& vertices,
                             double search_mm) {
  SCULPTOR_CHECK(vertices.size() == 3 * model.num_vertices(), InvalidArgument,
                 "face_penetration: {} values for a model of {} vertices", vertices.size(),
                 model.num_vertices());
  JointPoseOptions o;
  o.collision_search_mm = search_mm;
  const std::vector<Eigen::VectorXd> none;
  const JointProblem problem(model, none, o);
  return problem.penetration(vertices, problem.near_skull(vertices));
}

JointPoseReport learn_pose_jointly(SculptorModel& m, const RegisteredDataset& data,
                                   const JointPoseOptions& o) {
  SCULPTOR_CHECK(!data.posed.empty(), InvalidArgument,
                 "learn_pose_jointly: the dataset has no jaw-open scans (DIR/<subject>/open/)");
  std::vector<Eigen::VectorXd> scans;
  for (const PosedScan& p : data.posed) scans.push_back(p.vertices);
  return learn_pose_jointly(m, scans, o);
}

JointPoseReport learn_pose_jointly(SculptorModel& m, const std::vector<Eigen::VectorXd>& scans,
                                   const JointPoseOptions& o) {
  o.validate();
  SCULPTOR_CHECK(!scans.empty(), InvalidArgument, "learn_pose_jointly: no scans");
  SCULPTOR_CHECK(m.find_part("face") >= 0, InvalidArgument,
                 "learn_pose_jointly: the model has no face part");
  for (std::size_t s = 0; s < scans.size(); ++s)
    SCULPTOR_CHECK(scans[s].size() == 3 * m.num_vertices() && scans[s].allFinite(), InvalidArgument,
                   "learn_pose_jointly: scan {} has {} values (finite: {}), expected {} finite", s,
                   scans[s].size(), scans[s].allFinite(), 3 * m.num_vertices());
  JointProblem problem(m, scans, o);
  const int S = static_cast<int>(scans.size()), nf = problem.num_face(), k = problem.num_coeffs();
  Eigen::VectorXd x = problem.initial();

  JointPoseReport rep;
  rep.scans = S;
  auto record = [&](int iterations, const char* what) {
    problem.refresh_candidates(x);  // the candidates of the state reached
    EnergyTerms t;
    problem.evaluate(x, nullptr, &t);
    double sq = 0;
    Penetration pen;
    Eigen::VectorXd X, y;
    for (int s = 0; s < S; ++s) {
      problem.pose_scan(x, s, X, y);
      const Eigen::Index f0 = 3 * problem.face0();
      sq += (y.segment(f0, 3 * nf) - scans[static_cast<std::size_t>(s)].segment(f0, 3 * nf))
                .squaredNorm();
      const Penetration p = problem.penetration(y, problem.candidates(s));
      pen.count += p.count;
      pen.max_depth_mm = std::max(pen.max_depth_mm, p.max_depth_mm);
    }
    rep.energy.push_back(t);
    rep.lbfgs_iterations.push_back(iterations);
    rep.face_rms_mm.push_back(std::sqrt(sq / (static_cast<double>(S) * nf)));
    rep.penetrating.push_back(pen.count);
    rep.max_penetration_mm.push_back(pen.max_depth_mm);
    spdlog::info(
        "E_F round {} ({}): E = {:.6g} (vert {:.4g}, col {:.3g}, beta {:.3g}, gamma {:.3g}, W "
        "{:.3g}, P {:.3g}), "
        "face RMS {:.4f} mm, {} face vertices inside the skull (max {:.3f} mm), {} L-BFGS "
        "iterations",
        rep.energy.size() - 1, what, t.total(), t.vert, t.collision, t.shape, t.trait, t.weights,
        t.correctives, rep.face_rms_mm.back(), pen.count, pen.max_depth_mm, iterations);
  };
  record(0, "start");

  LBFGSpp::LBFGSBParam<double> param;
  param.m = o.lbfgs_memory;
  param.max_iterations = o.lbfgs_iterations;
  param.epsilon = 1e-10;
  param.epsilon_rel = 1e-10;
  param.past = 3;
  param.delta = 1e-8;
  for (int round = 1; round <= o.max_rounds; ++round) {
    const bool joint = o.optimise_pose_space && round > 1;
    if (joint && round == 2 && problem.mandible_observed()) {
      // Warm start: given the templates and poses of round 1, W and P of every face vertex by the
      // per-vertex Levenberg-Marquardt of pose_learning.hpp (E_F without E_col, the same
      // per-vertex balance); the joint L-BFGS-B rounds then start near their minimum.
      std::vector<Eigen::VectorXd> templates;
      Eigen::VectorXd X, y;
      for (int s = 0; s < S; ++s) {
        problem.pose_scan(x, s, X, y);
        templates.push_back(X);
      }
      SculptorModel warm = m;
      PoseLearningOptions po;
      po.lambda_weights = o.lambda_weights;
      po.lambda_correctives = o.lambda_correctives;
      learn_skinning_and_correctives(warm, templates, scans, po);
      const int face0 = problem.face0();
      for (int v = 0; v < nf; ++v) {
        x(v) = warm.lbs_weights(face0 + v, kJawJoint);
        for (int c = 0; c < 3; ++c)
          for (int kk = 0; kk < kNumPoseFeatures; ++kk)
            x(nf + 27 * v + 9 * c + kk) = warm.posedirs(3 * (face0 + v) + c, kk);
      }
      record(0, "W, P per vertex given the round-1 templates (warm start)");
    }
    Preconditioner pre;
    pre.scale = problem.scales(x);
    pre.p0 = nf;
    pre.np = nf;
    const Eigen::LLT<Eigen::Matrix<double, 9, 9>> llt(problem.pose_feature_gram(x));
    if (llt.info() == Eigen::Success) {
      pre.Cinv = llt.matrixU();  // L^T
      pre.C = pre.Cinv.inverse();
    }
    // E_col's hinge adds lambda_col to the curvature of the vertices it acts on.
    pre.vertex_factor = problem.collision_factors(x);
    for (int v = 0; v < nf; ++v) pre.scale(v) *= pre.vertex_factor(v);
    const Eigen::VectorXd& scale = pre.scale;
    Eigen::VectorXd z = pre.to_z(x);
    const double inf = std::numeric_limits<double>::infinity();
    Eigen::VectorXd lb = Eigen::VectorXd::Constant(z.size(), -inf),
                    ub = Eigen::VectorXd::Constant(z.size(), inf);
    if (joint) {
      lb.head(nf).setZero();
      ub.head(nf) = scale.head(nf).cwiseInverse();  // w in [0, 1]
    } else {
      lb.head(28 * nf) = z.head(28 * nf);  // W and P fixed
      ub.head(28 * nf) = z.head(28 * nf);
    }
    ScaledEnergy fn{problem, pre, x, problem.evaluate(x, nullptr, nullptr), 0};
    LBFGSpp::LBFGSBSolver<double> solver(param);
    int iterations = 0;
    double fz = 0;
    try {
      iterations = solver.minimize(fn, z, fz, lb, ub);
    } catch (const std::exception& ex) {
      // The line search found no lower point along the last direction: the best point seen stands.
      spdlog::debug("E_F round {}: L-BFGS-B stopped: {}", round, ex.what());
      iterations = -1;
    }
    x = fn.best_x;
    const double before = rep.energy.back().total();
    record(iterations, joint ? "joint" : "per-scan beta, gamma, theta");
    if (round > 1 && before - rep.energy.back().total() <= o.tolerance * before) break;
  }

  Eigen::VectorXd X, y;
  for (int s = 0; s < S; ++s) {
    const int off = problem.scan_offset(s);
    ScanPoseFit fit;
    fit.shape = x.segment(off, problem.num_shape());
    fit.trait = x.segment(off + problem.num_shape(), k - problem.num_shape());
    fit.jaw_rot = x.segment<3>(off + k);
    fit.jaw_trans = x.segment<3>(off + k + 3);
    problem.pose_scan(x, s, X, y);
    fit.template_vertices = X;
    fit.posed_vertices = y;
    rep.fits.push_back(std::move(fit));
  }
  if (o.optimise_pose_space) {
    const int face0 = problem.face0(), V = m.num_vertices();
    if (m.posedirs.rows() != 3 * V || m.posedirs.cols() != kNumPoseFeatures)
      m.posedirs.setZero(3 * V, kNumPoseFeatures);
    for (int v = 0; v < nf; ++v) {
      m.lbs_weights(face0 + v, kJawJoint) = static_cast<float>(x(v));
      m.lbs_weights(face0 + v, kRootJoint) = static_cast<float>(1.0 - x(v));
      for (int c = 0; c < 3; ++c)
        for (int kk = 0; kk < kNumPoseFeatures; ++kk)
          m.posedirs(3 * (face0 + v) + c, kk) = static_cast<float>(x(nf + 27 * v + 9 * c + kk));
    }
    m.posedirs_learned = true;
  }
  return rep;
}

}  // namespace sculptor::learning
