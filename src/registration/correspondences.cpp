#include "sculptor/registration/correspondences.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/threads.hpp"

namespace sculptor::registration {

void CorrespondenceOptions::validate() const {
  SCULPTOR_CHECK(max_distance_mm > 0, InvalidArgument,
                 "correspondences: max_distance_mm must be > 0, got {}", max_distance_mm);
  SCULPTOR_CHECK(max_normal_angle_deg > 0 && max_normal_angle_deg <= 180, InvalidArgument,
                 "correspondences: max_normal_angle_deg {} outside (0, 180]", max_normal_angle_deg);
  SCULPTOR_CHECK(max_target_samples >= 1, InvalidArgument,
                 "correspondences: max_target_samples must be >= 1");
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "correspondences: threads must be >= 0");
}

std::vector<int> sample_target_vertices(int num_vertices, int max_samples) {
  std::vector<int> out;
  const int stride = std::max(1, (num_vertices + max_samples - 1) / std::max(1, max_samples));
  for (int i = 0; i < num_vertices; i += stride) out.push_back(i);
  return out;
}

namespace {

// Template rim vertex -> closest point on the scan's boundary edges (zero normal: the
// registrations then use the point-to-point part only).
void add_boundary_matches(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F,
                          const SurfaceIndex& target, double max_distance, Correspondences& c) {
  const auto& te = target.boundary_edges();
  if (te.empty()) return;
  const std::vector<bool> rim = boundary_vertex_mask(F, static_cast<int>(V.rows()));
  const Eigen::MatrixX3d& T = target.vertices();
  for (int i = 0; i < V.rows(); ++i) {
    if (!rim[static_cast<size_t>(i)]) continue;
    const Eigen::Vector3d p = V.row(i).transpose();
    double best = max_distance * max_distance;
    Eigen::Vector3d q = Eigen::Vector3d::Zero();
    bool found = false;
    for (const auto& [a, b] : te) {
      const Eigen::Vector3d x = T.row(a).transpose(), d = T.row(b).transpose() - x;
      const double len2 = d.squaredNorm();
      const double t = len2 > 0 ? std::clamp((p - x).dot(d) / len2, 0.0, 1.0) : 0.0;
      const Eigen::Vector3d y = x + t * d;
      const double d2 = (p - y).squaredNorm();
      if (d2 <= best) {
        best = d2;
        q = y;
        found = true;
      }
    }
    if (!found) continue;
    c.vertex.push_back(i);
    c.target_point.push_back(q);
    c.target_normal.push_back(Eigen::Vector3d::Zero());
  }
}

}  // namespace

Correspondences find_correspondences(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F,
                                     const SurfaceIndex& target,
                                     const std::vector<int>& target_samples,
                                     const CorrespondenceOptions& o) {
  const int threads = thread_count(o.threads);
  const double cos_max = std::cos(o.max_normal_angle_deg * std::numbers::pi / 180.0);
  const Eigen::MatrixX3d N = per_vertex_normals(V, F);
  const int n = static_cast<int>(V.rows());
  Correspondences c;
  c.template_candidates = n;

  std::vector<SurfacePoint> fwd(static_cast<size_t>(n));
  std::vector<char> ok(static_cast<size_t>(n), 0);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d nv = N.row(i).transpose();
    if (nv.squaredNorm() == 0) continue;
    const SurfacePoint sp = target.closest_point(V.row(i).transpose());
    fwd[static_cast<size_t>(i)] = sp;
    ok[static_cast<size_t>(i)] = sp.distance <= o.max_distance_mm &&
                                 !(o.reject_target_boundary && sp.on_boundary) &&
                                 nv.dot(sp.normal) >= cos_max;
  }
  for (int i = 0; i < n; ++i) {
    if (!ok[static_cast<size_t>(i)]) continue;
    c.vertex.push_back(i);
    c.target_point.push_back(fwd[static_cast<size_t>(i)].point);
    c.target_normal.push_back(fwd[static_cast<size_t>(i)].normal);
  }
  if (o.match_boundaries) add_boundary_matches(V, F, target, o.max_distance_mm, c);
  if (!o.target_to_template || target_samples.empty()) return c;

  TriMesh deformed;
  deformed.V = V;
  deformed.F = F;
  const SurfaceIndex tindex(deformed);
  const auto m = static_cast<int>(target_samples.size());
  c.target_candidates = m;
  std::vector<SurfacePoint> back(static_cast<size_t>(m));
  std::vector<char> back_ok(static_cast<size_t>(m), 0);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int s = 0; s < m; ++s) {
    const int u = target_samples[static_cast<size_t>(s)];
    const Eigen::Vector3d p = target.vertices().row(u).transpose();
    const Eigen::Vector3d nu = target.vertex_normals().row(u).transpose();
    if (nu.squaredNorm() == 0 || target.boundary()[static_cast<size_t>(u)]) continue;
    const SurfacePoint sp = tindex.closest_point(p);
    if (sp.distance > o.max_distance_mm || (o.reject_template_boundary && sp.on_boundary)) continue;
    if (sp.normal.dot(nu) < cos_max) continue;
    back[static_cast<size_t>(s)] = sp;
    back_ok[static_cast<size_t>(s)] = 1;
  }
  for (int s = 0; s < m; ++s) {
    if (!back_ok[static_cast<size_t>(s)]) continue;
    const int u = target_samples[static_cast<size_t>(s)];
    c.back_face.push_back(back[static_cast<size_t>(s)].face);
    c.back_bary.push_back(back[static_cast<size_t>(s)].bary);
    c.back_point.push_back(target.vertices().row(u).transpose());
    c.back_normal.push_back(target.vertex_normals().row(u).transpose());
  }
  return c;
}

void check_registration_mesh(const TriMesh& mesh, const char* what, bool allow_nonmanifold) {
  SCULPTOR_CHECK(mesh.V.rows() >= 3 && mesh.F.rows() >= 1, InvalidArgument,
                 "{}: the mesh is empty ({} vertices, {} triangles)", what, mesh.V.rows(),
                 mesh.F.rows());
  SCULPTOR_CHECK(mesh.V.allFinite(), InvalidArgument, "{}: non-finite vertex coordinates", what);
  SCULPTOR_CHECK(mesh.F.minCoeff() >= 0 && mesh.F.maxCoeff() < mesh.V.rows(), InvalidArgument,
                 "{}: triangle indices outside 0..{}", what, mesh.V.rows() - 1);
  if (allow_nonmanifold) return;
  const int nonmanifold = count_nonmanifold_edges(mesh.F);
  SCULPTOR_CHECK(nonmanifold == 0, InvalidArgument,
                 "{}: {} edges are shared by more than two triangles (non-manifold); repair the "
                 "mesh first",
                 what, nonmanifold);
}

double mean_match_distance(const Eigen::MatrixX3d& V, const Correspondences& c) {
  if (c.vertex.empty()) return 0.0;
  double sum = 0;
  for (std::size_t m = 0; m < c.vertex.size(); ++m)
    sum += (V.row(c.vertex[m]).transpose() - c.target_point[m]).norm();
  return sum / static_cast<double>(c.vertex.size());
}

}  // namespace sculptor::registration
