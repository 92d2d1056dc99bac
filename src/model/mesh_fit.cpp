#include "sculptor/model/mesh_fit.hpp"

#include <omp.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <unordered_map>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/rigid.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/model/evaluate.hpp"

namespace sculptor {
namespace {

// Below this, a match's distance is not trimmed however small the median is (an exact fit has a
// median near zero and every match would otherwise be an outlier).
constexpr double kTrimFloorMm = 1.0;
// A barycentric coordinate this small puts the closest point on the opposite edge.
constexpr double kOnEdge = 1e-9;

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
         static_cast<std::uint32_t>(b);
}

// One scan part: its surface for closest points and which of its edges are open boundary.
struct ScanPart {
  int model_part = -1;
  std::unique_ptr<TriangleBvh> bvh;
  Eigen::MatrixX3i F;
  Eigen::MatrixX3d V;  // scan frame
  Eigen::MatrixX3d N;  // unit vertex normals (area-weighted)
  std::unordered_map<std::uint64_t, int> edge_uses;
  std::vector<int> samples;  // scan vertices matched to the model (scan -> model half)
};

std::unordered_map<std::uint64_t, int> count_edge_uses(const Eigen::MatrixX3i& F) {
  std::unordered_map<std::uint64_t, int> uses;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) ++uses[edge_key(F(f, c), F(f, (c + 1) % 3))];
  return uses;
}

// The closest point lies on edge (a, b) when the third corner's coordinate is ~0, at a corner
// when two are; either is the mesh's border when an edge there has one triangle.
bool on_boundary(const TriangleBvh::Closest& c, const Eigen::MatrixX3i& F,
                 const std::unordered_map<std::uint64_t, int>& edge_uses) {
  for (int i = 0; i < 3; ++i) {
    if (c.bary(i) > kOnEdge) continue;
    const int a = F(c.face, (i + 1) % 3), b = F(c.face, (i + 2) % 3);
    if (edge_uses.at(edge_key(a, b)) == 1) return true;
  }
  return false;
}

Eigen::Vector3d interpolated_normal(const Eigen::MatrixX3d& N, const Eigen::MatrixX3i& F,
                                    const TriangleBvh::Closest& c) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) n += c.bary(k) * N.row(F(c.face, k)).transpose();
  return n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
}

// A match from a scan vertex to the fitted part's surface (model frame).
struct BackMatch {
  TriangleBvh::Closest on_model;
  Eigen::Vector3d scan = Eigen::Vector3d::Zero();    // the scan vertex, model frame
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // the model's, at the closest point
  bool kept = false;
};

// Drops the kept distances above min(max_distance, max(trim x median, floor)).
template <typename Item, typename Distance>
void trim_matches(std::vector<Item>& items, Distance distance, bool Item::*kept, double trim,
                  double max_distance) {
  std::vector<double> d;
  for (const Item& r : items)
    if (r.*kept) d.push_back(distance(r));
  double limit = max_distance;
  if (trim > 0 && !d.empty()) {
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
    limit = std::min(limit, std::max(trim * d[d.size() / 2], kTrimFloorMm));
  }
  for (Item& r : items) r.*kept = r.*kept && distance(r) <= limit;
}

struct Match {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // scan frame
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // scan frame, unit
  double distance = 0;
  bool kept = false;
};

void validate_scan(const SculptorModel& m, const ScanSurface& s) {
  SCULPTOR_CHECK(m.find_part(s.part) >= 0, InvalidArgument,
                 "fit_to_surfaces: scan part '{}' is not a part of the model", s.part);
  SCULPTOR_CHECK(s.V.rows() >= 3 && s.F.rows() >= 1, InvalidArgument,
                 "fit_to_surfaces: scan part '{}' has {} vertices and {} triangles", s.part,
                 s.V.rows(), s.F.rows());
  SCULPTOR_CHECK(s.V.allFinite(), InvalidArgument,
                 "fit_to_surfaces: scan part '{}' has non-finite vertex coordinates", s.part);
  SCULPTOR_CHECK(s.F.minCoeff() >= 0 && s.F.maxCoeff() < s.V.rows(), InvalidArgument,
                 "fit_to_surfaces: scan part '{}' has triangle indices outside [0, {})", s.part,
                 s.V.rows());
}

// One Gauss-Newton step of the rigid placement, point to plane (Chen & Medioni 1992): the kept
// matches q = R c + t moved by a small rotation w and translation tau so that
// sum ((q + w x q + tau - x) . n)^2 is least; R, t updated with the exact rotation of w.
void rigid_step(const std::vector<ScanPart>& parts, const std::vector<std::vector<Match>>& matches,
                const Eigen::VectorXd& X, const SculptorModel& m, Eigen::Matrix3d& R,
                Eigen::Vector3d& t) {
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const ModelPart& mp = m.parts[static_cast<std::size_t>(parts[i].model_part)];
    for (int v = 0; v < mp.num_vertices; ++v) {
      const Match& r = matches[i][static_cast<std::size_t>(v)];
      if (!r.kept) continue;
      const Eigen::Vector3d q = R * r.point + t, n = R * r.normal;
      Eigen::Matrix<double, 6, 1> J;
      J.head<3>() = q.cross(n);
      J.tail<3>() = n;
      const double e = (q - X.segment<3>(3 * (mp.first_vertex + v))).dot(n);
      H.noalias() += J * J.transpose();
      g.noalias() += J * e;
    }
  }
  H.diagonal().array() += 1e-9 * (1.0 + H.diagonal().maxCoeff());
  const Eigen::Matrix<double, 6, 1> step = -H.ldlt().solve(g);
  SCULPTOR_CHECK(step.allFinite(), NumericalError, "fit_to_surfaces: the rigid step is not finite");
  const Eigen::Matrix3d dR = rodrigues(Eigen::Vector3d(step.head<3>()));
  R = dR * R;
  t = dR * t + step.tail<3>();
}

// One Gauss-Newton step, without pose, of (beta, gamma) and the rigid placement together:
//   min 1/n sum_v |S_v (T_v + B_v c - (q_v + w x q_v + tau))|^2 + lambda |c|^2
// (q_v: the match in the model frame, (w, tau): a small rigid motion of the scan). The model
// is linear in c, so c is solved exactly; R, t take the exact rotation of w.
struct IdentityStep {
  int ks = 0, kt = 0;
  std::vector<int> observed;  // vertices of the fitted parts
  Eigen::MatrixXd basis;      // 3 x observed rows, k columns
  Eigen::VectorXd mean;       // 3 x observed
  ModelEvaluator evaluator;

  IdentityStep(const SculptorModel& m, const FitOptions& fo) : evaluator(m) {
    ks = fo.num_shape == -1 ? m.num_shape() : fo.num_shape;
    kt = fo.num_trait == -1 ? m.num_trait() : fo.num_trait;
    SCULPTOR_CHECK(ks + kt > 0, InvalidArgument, "fit_to_surfaces: no components to fit");
    for (const Eigen::Index r : part_rows(m, fo.parts))
      if (r % 3 == 0) observed.push_back(static_cast<int>(r / 3));
    const auto n = static_cast<Eigen::Index>(observed.size());
    basis.resize(3 * n, ks + kt);
    mean.resize(3 * n);
    for (Eigen::Index j = 0; j < n; ++j) {
      const int v = observed[static_cast<std::size_t>(j)];
      mean.segment<3>(3 * j) = m.v_template.row(v).transpose().cast<double>();
      basis.block(3 * j, 0, 3, ks) = m.shapedirs.block(3 * v, 0, 3, ks).cast<double>();
      basis.block(3 * j, ks, 3, kt) = m.traitdirs.block(3 * v, 0, 3, kt).cast<double>();
    }
  }

  void step(const Eigen::VectorXd& y, const std::vector<Eigen::Matrix3d>& S, bool rigid,
            const FitOptions& fo, PoseFitResult& cur, Eigen::Matrix3d& R, Eigen::Vector3d& t) const {
    const int k = ks + kt, np = k + (rigid ? 6 : 0);
    const int nv = static_cast<int>(observed.size());
    Eigen::VectorXd c(k);
    c << cur.shape, cur.trait;
    constexpr int kChunk = 256;
    const int chunks = (nv + kChunk - 1) / kChunk;
    const int threads = std::max(1, std::min(omp_get_max_threads(), chunks));
    std::vector<Eigen::MatrixXd> Ht(static_cast<std::size_t>(threads), Eigen::MatrixXd::Zero(np, np));
    std::vector<Eigen::VectorXd> gt(static_cast<std::size_t>(threads), Eigen::VectorXd::Zero(np));
    std::vector<int> used(static_cast<std::size_t>(threads), 0);
#pragma omp parallel num_threads(threads)
    {
      const auto me = static_cast<std::size_t>(omp_get_thread_num());
      Eigen::MatrixXd J(3 * kChunk, np);
      Eigen::VectorXd r(3 * kChunk);
#pragma omp for schedule(static)
      for (int ch = 0; ch < chunks; ++ch) {
        int rows = 0;
        for (int j = ch * kChunk; j < std::min(nv, (ch + 1) * kChunk); ++j) {
          const int v = observed[static_cast<std::size_t>(j)];
          const Eigen::Matrix3d& Sv = S[static_cast<std::size_t>(v)];
          if (Sv.isZero()) continue;
          const Eigen::Vector3d q = y.segment<3>(3 * v);
          const Eigen::Vector3d x = mean.segment<3>(3 * j) + basis.middleRows<3>(3 * j) * c;
          for (int col = 0; col < k; ++col)
            J.block<3, 1>(rows, col) = Sv * Eigen::Vector3d(basis.block<3, 1>(3 * j, col));
          if (rigid) {
            Eigen::Matrix3d qx;  // [q]x: d(-(w x q))/dw
            qx << 0, -q(2), q(1), q(2), 0, -q(0), -q(1), q(0), 0;
            J.block<3, 3>(rows, k) = Sv * qx;
            J.block<3, 3>(rows, k + 3) = -Sv;
          }
          r.segment<3>(rows) = Sv * (x - q);
          rows += 3;
          ++used[me];
        }
        if (rows == 0) continue;
        Ht[me].selfadjointView<Eigen::Lower>().rankUpdate(J.topRows(rows).transpose());
        gt[me].noalias() += J.topRows(rows).transpose() * r.head(rows);
      }
    }
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(np, np);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(np);
    int n = 0;
    for (int th = 0; th < threads; ++th) {
      H += Ht[static_cast<std::size_t>(th)].selfadjointView<Eigen::Lower>();
      g += gt[static_cast<std::size_t>(th)];
      n += used[static_cast<std::size_t>(th)];
    }
    H /= std::max(n, 1);
    g /= std::max(n, 1);
    H.diagonal().head(ks).array() += fo.lambda_shape;
    H.diagonal().segment(ks, kt).array() += fo.lambda_trait;
    g.head(ks) += fo.lambda_shape * c.head(ks);
    g.segment(ks, kt) += fo.lambda_trait * c.tail(kt);
    if (rigid) H.diagonal().tail(6).array() += 1e-9 * (1.0 + H.diagonal().tail(6).maxCoeff());
    const Eigen::VectorXd step = -H.ldlt().solve(g);
    SCULPTOR_CHECK(step.allFinite(), NumericalError,
                   "fit_to_surfaces: the identity step is not finite (no regularisation and too few "
                   "matches?)");
    c += step.head(k);
    if (rigid) {
      const Eigen::Matrix3d dR = rodrigues(Eigen::Vector3d(step.segment<3>(k)));
      R = dR * R;
      t = dR * t + step.segment<3>(k + 3);
    }
    cur.shape = c.head(ks);
    cur.trait = c.tail(kt);
    ForwardBatch batch;
    evaluator.evaluate({cur.params()}, batch);
    cur.vertices = batch.vertices.row(0).transpose().cast<double>();
    cur.template_vertices = cur.vertices;
  }
};

}  // namespace

void MeshFitOptions::validate() const {
  SCULPTOR_CHECK(max_rounds >= 1 && tolerance_mm >= 0 && max_distance_mm > 0 && trim >= 0 &&
                     tangential_weight >= 0 && tangential_weight <= 1 &&
                     max_normal_angle_deg > 0 && max_normal_angle_deg <= 180 &&
                     scan_to_model_weight >= 0,
                 InvalidArgument,
                 "MeshFitOptions: max_rounds {} must be >= 1, tolerance_mm {} >= 0, max_distance_mm "
                 "{} > 0, trim {} >= 0, tangential_weight {} in [0, 1], max_normal_angle_deg {} in "
                 "(0, 180], scan_to_model_weight {} >= 0",
                 max_rounds, tolerance_mm, max_distance_mm, trim, tangential_weight,
                 max_normal_angle_deg, scan_to_model_weight);
  SCULPTOR_CHECK(initial_rotation.allFinite() && initial_translation.allFinite() &&
                     (initial_rotation.transpose() * initial_rotation -
                      Eigen::Matrix3d::Identity())
                             .norm() < 1e-6 &&
                     initial_rotation.determinant() > 0,
                 InvalidArgument, "MeshFitOptions: initial_rotation is not a rotation");
}

MeshFitResult fit_to_surfaces(const SculptorModel& m, const std::vector<ScanSurface>& scans,
                              const FitOptions& fit, const PoseFitOptions& pose,
                              const MeshFitOptions& o) {
  o.validate();
  SCULPTOR_CHECK(!scans.empty(), InvalidArgument, "fit_to_surfaces: no scan surfaces");
  std::vector<ScanPart> parts(scans.size());
  FitOptions fo = fit;
  fo.parts.clear();
  for (std::size_t i = 0; i < scans.size(); ++i) {
    const ScanSurface& s = scans[i];
    validate_scan(m, s);
    SCULPTOR_CHECK(std::find(fo.parts.begin(), fo.parts.end(), s.part) == fo.parts.end(),
                   InvalidArgument, "fit_to_surfaces: scan part '{}' is given twice", s.part);
    fo.parts.push_back(s.part);
    parts[i].model_part = m.find_part(s.part);
    parts[i].bvh = std::make_unique<TriangleBvh>(s.V, s.F);
    parts[i].F = s.F;
    parts[i].V = s.V;
    parts[i].N = per_vertex_normals(s.V, s.F);
    parts[i].edge_uses = count_edge_uses(s.F);
    // At most about twice the model part's vertex count of scan vertices, evenly strided.
    const int nv = m.parts[static_cast<std::size_t>(parts[i].model_part)].num_vertices;
    const int stride = std::max(1, static_cast<int>(s.V.rows() / (2 * nv)));
    for (int v = 0; v < s.V.rows(); v += stride) parts[i].samples.push_back(v);
  }
  fo.validate(m);
  std::unique_ptr<PoseFitter> posed;
  std::unique_ptr<IdentityStep> identity;
  if (o.pose) posed = std::make_unique<PoseFitter>(m, fo, pose);
  else identity = std::make_unique<IdentityStep>(m, fo);

  const Eigen::Index D = 3 * static_cast<Eigen::Index>(m.num_vertices());
  MeshFitResult out;
  out.rotation = o.initial_rotation;
  out.translation = o.initial_translation;
  PoseFitResult& cur = out.fit;
  const int ks = o.pose ? posed->num_shape() : identity->ks;
  const int kt = o.pose ? posed->num_trait() : identity->kt;
  cur.shape = Eigen::VectorXd::Zero(ks);
  cur.trait = Eigen::VectorXd::Zero(kt);
  cur.vertices = Eigen::Map<const Eigen::VectorXf>(m.v_template.data(), D).cast<double>();
  cur.template_vertices = cur.vertices;

  std::vector<std::vector<Match>> matches(scans.size());
  std::vector<std::vector<BackMatch>> back(scans.size());
  std::vector<std::unordered_map<std::uint64_t, int>> model_edges;
  for (const ScanPart& sp : parts)
    model_edges.push_back(count_edge_uses(m.parts[static_cast<std::size_t>(sp.model_part)].faces));
  const double min_cos = std::cos(o.max_normal_angle_deg * 3.14159265358979323846 / 180.0);
  // Both halves of the matching for the current fit: model vertices to the scan (matches, scan
  // frame) and scan vertices to the fitted surface (back, model frame).
  auto match_all = [&](MeshFitRound& rec) {
    double sq = 0, back_sq = 0;
    int observed = 0;
    rec.matched = rec.scan_matched = 0;
    const Eigen::Matrix3d& R = out.rotation;
    const Eigen::Vector3d& t = out.translation;
    const Eigen::Matrix3d Rt = R.transpose();
    for (std::size_t i = 0; i < scans.size(); ++i) {
      const ModelPart& mp = m.parts[static_cast<std::size_t>(parts[i].model_part)];
      const ScanPart& sp = parts[i];
      Eigen::MatrixX3d fitted(mp.num_vertices, 3);
      for (int v = 0; v < mp.num_vertices; ++v)
        fitted.row(v) = cur.vertices.segment<3>(3 * (mp.first_vertex + v)).transpose();
      const Eigen::MatrixX3d normals = per_vertex_normals(fitted, mp.faces);
      std::vector<Match>& mi = matches[i];
      mi.assign(static_cast<std::size_t>(mp.num_vertices), Match{});
#pragma omp parallel for schedule(static)
      for (int v = 0; v < mp.num_vertices; ++v) {
        const TriangleBvh::Closest c =
            sp.bvh->closest_point(Rt * (fitted.row(v).transpose() - t), o.max_distance_mm);
        Match& r = mi[static_cast<std::size_t>(v)];
        if (c.face < 0) continue;
        r.point = c.point;
        r.normal = interpolated_normal(sp.N, sp.F, c);
        r.distance = c.distance;
        r.kept = !(o.reject_boundary && on_boundary(c, sp.F, sp.edge_uses)) &&
                 (R * r.normal).dot(normals.row(v).transpose()) >= min_cos;
      }
      trim_matches(mi, [](const Match& r) { return r.distance; }, &Match::kept, o.trim,
                   o.max_distance_mm);
      for (const Match& r : mi) {
        if (!r.kept) continue;
        ++rec.matched;
        sq += r.distance * r.distance;
      }
      observed += mp.num_vertices;
      if (o.scan_to_model_weight == 0) continue;
      const TriangleBvh model_surface(fitted, mp.faces);
      std::vector<BackMatch>& bi = back[i];
      bi.assign(sp.samples.size(), BackMatch{});
#pragma omp parallel for schedule(static)
      for (std::size_t j = 0; j < sp.samples.size(); ++j) {
        BackMatch& b = bi[j];
        const int sv = sp.samples[j];
        b.scan = R * sp.V.row(sv).transpose() + t;
        b.on_model = model_surface.closest_point(b.scan, o.max_distance_mm);
        if (b.on_model.face < 0) continue;
        b.normal = interpolated_normal(normals, mp.faces, b.on_model);
        b.kept = !on_boundary(b.on_model, mp.faces, model_edges[i]) &&
                 (R * sp.N.row(sv).transpose()).dot(b.normal) >= min_cos;
      }
      trim_matches(bi, [](const BackMatch& b) { return b.on_model.distance; }, &BackMatch::kept,
                   o.trim, o.max_distance_mm);
      for (const BackMatch& b : bi) {
        if (!b.kept) continue;
        ++rec.scan_matched;
        back_sq += b.on_model.distance * b.on_model.distance;
      }
    }
    rec.dropped = observed - rec.matched;
    SCULPTOR_CHECK(rec.matched >= 3, NumericalError,
                   "fit_to_surfaces: {} of {} model vertices have a match within {} mm of the scan "
                   "(is the scan in the model's frame? see MeshFitOptions.initial_rotation)",
                   rec.matched, rec.matched + rec.dropped, o.max_distance_mm);
    rec.rms_mm = std::sqrt(sq / rec.matched);
    rec.scan_rms_mm = rec.scan_matched ? std::sqrt(back_sq / rec.scan_matched) : 0.0;
  };

  // Per-vertex quadratics (x - y)^T A (x - y) of both halves, merged into one target y and
  // sqrt weight S = A^(1/2) per vertex. A model vertex's match: A = S0^2 with S0 = n n^T +
  // w (I - n n^T) (w: tangential_weight; point-to-plane for w = 0). A scan vertex's match at
  // barycentric b on triangle (j0, j1, j2) of the fitted surface, residual p - s: b_j of it to
  // each corner as the target x_j + (s - p) (the same gradient as the exact term), scaled so that
  // the half weighs scan_to_model_weight x the other.
  auto targets = [&](const MeshFitRound& rec, Eigen::VectorXd& y, std::vector<Eigen::Matrix3d>& S) {
    const auto V = static_cast<std::size_t>(m.num_vertices());
    std::vector<Eigen::Matrix3d> A(V, Eigen::Matrix3d::Zero());
    std::vector<Eigen::Vector3d> Ay(V, Eigen::Vector3d::Zero());
    const double w2 = o.tangential_weight * o.tangential_weight;
    auto quadric = [&](const Eigen::Vector3d& n) {
      return Eigen::Matrix3d(n * n.transpose() + w2 * (Eigen::Matrix3d::Identity() - n * n.transpose()));
    };
    const double back_scale =
        rec.scan_matched ? o.scan_to_model_weight * rec.matched / rec.scan_matched : 0.0;
    for (std::size_t i = 0; i < scans.size(); ++i) {
      const ModelPart& mp = m.parts[static_cast<std::size_t>(parts[i].model_part)];
      for (int v = 0; v < mp.num_vertices; ++v) {
        const Match& r = matches[i][static_cast<std::size_t>(v)];
        if (!r.kept) continue;
        const auto g = static_cast<std::size_t>(mp.first_vertex + v);
        const Eigen::Matrix3d Q = quadric(out.rotation * r.normal);
        A[g] += Q;
        Ay[g] += Q * (out.rotation * r.point + out.translation);
      }
      if (back_scale == 0) continue;
      for (const BackMatch& b : back[i]) {
        if (!b.kept) continue;
        const Eigen::Matrix3d Q = quadric(b.normal);
        const Eigen::Vector3d shift = b.scan - b.on_model.point;
        for (int k = 0; k < 3; ++k) {
          const auto g = static_cast<std::size_t>(mp.first_vertex + mp.faces(b.on_model.face, k));
          const double wk = back_scale * b.on_model.bary(k);
          A[g] += wk * Q;
          Ay[g] += wk * Q * (cur.vertices.segment<3>(3 * static_cast<Eigen::Index>(g)) + shift);
        }
      }
    }
    y = cur.vertices;  // a vertex without a quadric keeps S = 0: never read
    S.assign(V, Eigen::Matrix3d::Zero());
    for (std::size_t g = 0; g < V; ++g) {
      if (A[g].isZero()) continue;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A[g]);
      const Eigen::Vector3d lam = eig.eigenvalues().cwiseMax(0.0);
      const double floor = 1e-12 * lam.maxCoeff();
      Eigen::Vector3d inv, root;
      for (int k = 0; k < 3; ++k) {
        inv(k) = lam(k) > floor ? 1.0 / lam(k) : 0.0;
        root(k) = std::sqrt(lam(k));
      }
      const Eigen::Matrix3d& U = eig.eigenvectors();
      const Eigen::Vector3d x = cur.vertices.segment<3>(3 * static_cast<Eigen::Index>(g));
      y.segment<3>(3 * static_cast<Eigen::Index>(g)) = x + U * inv.asDiagonal() * U.transpose() * (Ay[g] - A[g] * x);
      S[g] = U * root.asDiagonal() * U.transpose();
    }
  };

  double prev = std::numeric_limits<double>::infinity(), prev_back = prev;
  for (int round = 0; round < o.max_rounds; ++round) {
    MeshFitRound rec;
    match_all(rec);
    out.rounds.push_back(rec);
    if (std::abs(prev - rec.rms_mm) < o.tolerance_mm &&
        std::abs(prev_back - rec.scan_rms_mm) < o.tolerance_mm) {
      out.converged = true;
      break;
    }
    prev = rec.rms_mm;
    prev_back = rec.scan_rms_mm;
    std::vector<Eigen::Matrix3d> S;
    Eigen::VectorXd y;
    if (o.pose && o.rigid) {
      // The rigid placement by its own point-to-plane step (model -> scan matches) first.
      rigid_step(parts, matches, cur.vertices, m, out.rotation, out.translation);
      match_all(rec);
    }
    targets(rec, y, S);
    if (o.pose) cur = posed->fit(y, &cur, &S);
    else identity->step(y, S, o.rigid, fo, cur, out.rotation, out.translation);
  }
  if (!out.converged) {
    MeshFitRound rec;
    match_all(rec);
    out.rounds.push_back(rec);
  }
  // The energy of the final fit against its final matches.
  double sq = 0;
  int n = 0;
  for (std::size_t i = 0; i < scans.size(); ++i) {
    const ModelPart& mp = m.parts[static_cast<std::size_t>(parts[i].model_part)];
    MeshFitPart pr;
    pr.name = mp.name;
    pr.vertices = mp.num_vertices;
    double part_sq = 0;
    for (const Match& r : matches[i]) {
      if (!r.kept) continue;
      ++pr.matched;
      part_sq += r.distance * r.distance;
      pr.model_to_scan_max_mm = std::max(pr.model_to_scan_max_mm, r.distance);
    }
    pr.model_to_scan_rms_mm = pr.matched ? std::sqrt(part_sq / pr.matched) : 0.0;
    sq += part_sq;
    n += pr.matched;
    // Scan vertices to the fitted part (in the model frame).
    Eigen::MatrixX3d fv(mp.num_vertices, 3);
    for (int v = 0; v < mp.num_vertices; ++v)
      fv.row(v) = cur.vertices.segment<3>(3 * (mp.first_vertex + v)).transpose();
    const TriangleBvh fitted(fv, mp.faces);
    const ScanSurface& s = scans[i];
    double back_sq = 0, back_max = 0;
#pragma omp parallel for schedule(static) reduction(+ : back_sq) reduction(max : back_max)
    for (Eigen::Index v = 0; v < s.V.rows(); ++v) {
      const Eigen::Vector3d p = out.rotation * s.V.row(v).transpose() + out.translation;
      const double d = fitted.closest_point(p).distance;
      back_sq += d * d;
      back_max = std::max(back_max, d);
    }
    pr.scan_to_model_rms_mm = std::sqrt(back_sq / static_cast<double>(s.V.rows()));
    pr.scan_to_model_max_mm = back_max;
    out.parts.push_back(pr);
  }
  cur.data_term = n ? sq / n : 0.0;
  cur.energy = cur.data_term + fo.lambda_shape * cur.shape.squaredNorm() +
               fo.lambda_trait * cur.trait.squaredNorm();
  return out;
}

int landmark_alignment(const SculptorModel& m, const io::LandmarkSet& scan, Eigen::Matrix3d& R,
                       Eigen::Vector3d& t) {
  SCULPTOR_CHECK(scan.points.allFinite(), InvalidArgument,
                 "landmark_alignment: the scan's landmarks are not finite");
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<std::string> used;
  for (const LandmarkGroup& g : m.landmarks) {
    for (std::size_t k = 0; k < g.names.size(); ++k) {
      const std::string& name = g.names[k];
      if (std::find(used.begin(), used.end(), name) != used.end()) continue;
      const auto it = std::find(scan.names.begin(), scan.names.end(), name);
      if (it == scan.names.end()) continue;
      used.push_back(name);
      const auto row = static_cast<Eigen::Index>(k);
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      for (int c = 0; c < 3; ++c)
        p += static_cast<double>(g.weights(row, c)) *
             m.v_template.row(g.vertices(row, c)).transpose().cast<double>();
      dst.push_back(p);
      src.push_back(scan.points.row(it - scan.names.begin()).transpose());
    }
  }
  const auto n = static_cast<Eigen::Index>(src.size());
  SCULPTOR_CHECK(n >= 3, InvalidArgument,
                 "landmark_alignment: {} of the scan's {} landmark names are model landmarks; at "
                 "least 3 are needed",
                 n, scan.names.size());
  Eigen::MatrixX3d S(n, 3), T(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    S.row(i) = src[static_cast<std::size_t>(i)].transpose();
    T.row(i) = dst[static_cast<std::size_t>(i)].transpose();
  }
  const SimilarityTransform X = procrustes(S, T);  // rigid: no scale
  R = X.R;
  t = X.t;
  return static_cast<int>(n);
}

}  // namespace sculptor
