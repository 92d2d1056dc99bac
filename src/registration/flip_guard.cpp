#include "sculptor/registration/flip_guard.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor::registration {
namespace {

Eigen::Vector3d cross_of(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F, int f) {
  const Eigen::Vector3d a = V.row(F(f, 0)).transpose();
  return (V.row(F(f, 1)).transpose() - a).cross(V.row(F(f, 2)).transpose() - a);
}

bool bad_triangle(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& R, const Eigen::MatrixX3i& F,
                  int f, double cos_limit, double area_ratio) {
  const Eigen::Vector3d n0 = cross_of(R, F, f);
  const double a0 = n0.norm();
  if (!(a0 > 0)) return false;  // degenerate in the template itself: nothing to repair against
  const Eigen::Vector3d n = cross_of(V, F, f);
  const double a = n.norm();
  if (!std::isfinite(a) || a < area_ratio * a0) return true;
  return n.dot(n0) < cos_limit * a * a0;
}

std::vector<int> bad_faces(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& R,
                           const Eigen::MatrixX3i& F, const FlipRepairOptions& o) {
  const double c = std::cos(o.max_normal_turn_deg * M_PI / 180.0);
  std::vector<int> out;
  for (int f = 0; f < F.rows(); ++f)
    if (bad_triangle(V, R, F, f, c, o.min_area_ratio)) out.push_back(f);
  return out;
}

}  // namespace

int count_bad_triangles(const Eigen::MatrixX3d& V, const Eigen::MatrixX3d& reference,
                        const Eigen::MatrixX3i& F, const FlipRepairOptions& options) {
  return static_cast<int>(bad_faces(V, reference, F, options).size());
}

FlipRepairReport repair_flips(Eigen::MatrixX3d& V, const Eigen::MatrixX3d& reference,
                              const Eigen::MatrixX3i& F, const FlipRepairOptions& options) {
  SCULPTOR_CHECK(V.rows() == reference.rows(), InvalidArgument,
                 "repair_flips: {} vertices but {} reference vertices", V.rows(), reference.rows());
  SCULPTOR_CHECK(options.max_normal_turn_deg > 0 && options.max_normal_turn_deg <= 90 &&
                     options.min_area_ratio >= 0 && options.min_area_ratio < 1 &&
                     options.max_rounds >= 0,
                 InvalidArgument, "repair_flips: invalid options");
  FlipRepairReport rep;
  std::vector<int> bad = bad_faces(V, reference, F, options);
  rep.bad_before = static_cast<int>(bad.size());
  if (bad.empty()) return rep;
  const int n = static_cast<int>(V.rows());
  const std::vector<std::vector<int>> nb = vertex_neighbours(F, n);
  const Eigen::MatrixX3d V_in = V;
  Eigen::MatrixX3d D = V - reference;
  std::vector<char> in_region(static_cast<size_t>(n), 0);
  for (int round = 0; round < options.max_rounds && !bad.empty(); ++round) {
    rep.rounds = round + 1;
    // Region: the bad triangles' vertices plus (1 + round / 4) rings.
    std::vector<int> region;
    std::fill(in_region.begin(), in_region.end(), 0);
    for (int f : bad)
      for (int k = 0; k < 3; ++k)
        if (!in_region[static_cast<size_t>(F(f, k))]) {
          in_region[static_cast<size_t>(F(f, k))] = 1;
          region.push_back(F(f, k));
        }
    const int rings = 1 + round / 4;
    for (int r = 0; r < rings; ++r) {
      const size_t end = region.size();
      for (size_t q = 0; q < end; ++q)
        for (int j : nb[static_cast<size_t>(region[q])])
          if (!in_region[static_cast<size_t>(j)]) {
            in_region[static_cast<size_t>(j)] = 1;
            region.push_back(j);
          }
    }
    for (int sweep = 0; sweep < 8; ++sweep) {
      Eigen::MatrixX3d next(static_cast<Eigen::Index>(region.size()), 3);
      for (size_t q = 0; q < region.size(); ++q) {
        const auto& ring = nb[static_cast<size_t>(region[q])];
        Eigen::RowVector3d s = D.row(region[q]);  // keep a little of itself (damped Jacobi)
        for (int j : ring) s += D.row(j);
        next.row(static_cast<Eigen::Index>(q)) = s / static_cast<double>(ring.size() + 1);
      }
      for (size_t q = 0; q < region.size(); ++q) D.row(region[q]) = next.row(static_cast<Eigen::Index>(q));
    }
    V = reference + D;
    bad = bad_faces(V, reference, F, options);
  }
  rep.bad_after = static_cast<int>(bad.size());
  for (int i = 0; i < n; ++i)
    if ((V.row(i) - V_in.row(i)).squaredNorm() > 0) ++rep.vertices_moved;
  return rep;
}

}  // namespace sculptor::registration
