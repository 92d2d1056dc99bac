#include "sculptor/registration/placement.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <limits>
#include <fmt/format.h>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/core/threads.hpp"

namespace sculptor::registration {

void PlacementOptions::validate() const {
  SCULPTOR_CHECK(score_cap_mm > 0, InvalidArgument, "placement: score_cap_mm must be > 0");
  SCULPTOR_CHECK(prefer_earlier_within > 0 && prefer_earlier_within <= 1, InvalidArgument,
                 "placement: prefer_earlier_within {} outside (0, 1]", prefer_earlier_within);
  SCULPTOR_CHECK(max_points >= 10, InvalidArgument, "placement: max_points must be >= 10");
  icp.validate();
}

namespace {

double score(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& N, const SurfaceIndex& index,
             double cap, int threads) {
  double sum = 0;
#pragma omp parallel for num_threads(thread_count(threads)) schedule(static) reduction(+ : sum)
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const SurfacePoint sp = index.closest_point(V.row(i).transpose());
    const bool facing = sp.normal.dot(N.row(i).transpose()) >= 0;
    sum += facing ? std::min(sp.distance, cap) : cap;
  }
  return V.rows() > 0 ? sum / static_cast<double>(V.rows()) : cap;
}

// Centroid and principal axes (columns, by decreasing variance) of a mesh's vertices.
std::pair<Eigen::Vector3d, Eigen::Matrix3d> principal_axes(const Eigen::MatrixX3d& V) {
  const Eigen::Vector3d c = V.colwise().mean().transpose();
  const Eigen::MatrixX3d X = V.rowwise() - c.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(X.transpose() * X);
  Eigen::Matrix3d E = es.eigenvectors().rowwise().reverse();
  if (E.determinant() < 0) E.col(2) *= -1.0;
  return {c, E};
}

// Every k-th vertex of a mesh and its normal, k the smallest stride that keeps <= max_points.
std::pair<Eigen::MatrixX3d, Eigen::MatrixX3d> strided(const TriMesh& mesh, int max_points) {
  const Eigen::MatrixX3d N = per_vertex_normals(mesh.V, mesh.F);
  const Eigen::Index stride = std::max<Eigen::Index>(1, (mesh.V.rows() + max_points - 1) / max_points);
  const Eigen::Index m = (mesh.V.rows() + stride - 1) / stride;
  Eigen::MatrixX3d P(m, 3), PN(m, 3);
  for (Eigen::Index i = 0; i < m; ++i) {
    P.row(i) = mesh.V.row(i * stride);
    PN.row(i) = N.row(i * stride);
  }
  return {P, PN};
}

}  // namespace

Placement place_rigidly(const TriMesh& templ, const TriMesh& scan, const PlacementOptions& o) {
  o.validate();
  SCULPTOR_CHECK(templ.V.rows() >= 3 && scan.V.rows() >= 3, InvalidArgument,
                 "placement: the template ({} vertices) and the scan ({}) need >= 3 vertices",
                 templ.V.rows(), scan.V.rows());
  const auto [ct, Et] = principal_axes(templ.V);
  const auto [cs, Es] = principal_axes(scan.V);
  std::vector<std::pair<std::string, SimilarityTransform>> starts;
  starts.emplace_back("as given", SimilarityTransform{});
  SimilarityTransform centroids;
  centroids.t = cs - ct;
  starts.emplace_back("centroids", centroids);
  if (o.principal_axes) {
    // The four sign choices of the first two axes (the third follows: a proper rotation).
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d d(k & 1 ? -1.0 : 1.0, k & 2 ? -1.0 : 1.0, (k == 1 || k == 2) ? -1.0 : 1.0);
      SimilarityTransform T;
      T.R = Es * d.asDiagonal() * Et.transpose();
      T.t = cs - T.R * ct;
      starts.emplace_back(fmt::format("principal axes {}", k + 1), T);
    }
  }
  const SurfaceIndex index(scan);
  // Candidates are refined and told apart on at most max_points vertices of each (a stride).
  const auto [P, N0] = strided(templ, o.max_points);
  const auto [Q, NQ] = strided(scan, o.max_points);  // the scan's side of the two-sided score
  const SurfaceIndex template_index(templ);
  IcpOptions icp_opts = o.icp;
  icp_opts.threads = o.threads;
  Placement best;
  double best_score = 0;
  std::string first_error;
  for (std::size_t c = 0; c < starts.size(); ++c) {
    // A start far from the scan (e.g. a scan 1.6 m from the origin, "as given") can leave ICP
    // without a single match: that candidate drops out, the others still run.
    SimilarityTransform T;
    try {
      T = icp(P, N0, index, icp_opts, starts[c].second).transform;
    } catch (const Error& e) {
      if (first_error.empty()) first_error = fmt::format("{}: {}", starts[c].first, e.what());
      best.candidate_scores_mm.push_back(std::numeric_limits<double>::infinity());
      best.candidate_names.push_back(starts[c].first);
      best.candidates.push_back(starts[c].second);
      continue;
    }
    double s = score(T.apply(P), N0 * T.R.transpose(), index, o.score_cap_mm, o.threads);
    if (o.two_sided) {
      // The scan's points against the placed template, the same way (capped: a scan with more
      // around it than the template costs at most the cap there, the same for every candidate).
      const SimilarityTransform inv = T.inverse();
      s = 0.5 * (s + score(inv.apply(Q), NQ * inv.R.transpose(), template_index, o.score_cap_mm, o.threads));
    }
    best.candidate_scores_mm.push_back(s);
    best.candidate_names.push_back(starts[c].first);
    best.candidates.push_back(T);
    if (best.chosen.empty() || s < o.prefer_earlier_within * best_score) {
      best.transform = T;
      best.chosen = starts[c].first;
      best.score_mm = s;
      best_score = s;
    }
  }
  SCULPTOR_CHECK(!best.chosen.empty(), InvalidArgument, "placement: every start failed (first: {})", first_error);
  return best;
}

}  // namespace sculptor::registration
