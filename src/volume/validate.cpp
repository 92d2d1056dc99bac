#include "sculptor/volume/validate.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <map>

#include "sculptor/core/surface_distance.hpp"

namespace sculptor::volume {

double labelled_area_fraction(const TriMesh& gt, const TriMesh& own, const TriMesh& other) {
  Eigen::MatrixX3d c(gt.num_faces(), 3);
  Eigen::VectorXd area(gt.num_faces());
  for (int f = 0; f < gt.num_faces(); ++f) {
    const Eigen::Vector3d a = gt.V.row(gt.F(f, 0)), b = gt.V.row(gt.F(f, 1)), d = gt.V.row(gt.F(f, 2));
    c.row(f) = ((a + b + d) / 3).transpose();
    area(f) = 0.5 * (b - a).cross(d - a).norm();
  }
  if (own.num_faces() == 0) return 0.0;
  const Eigen::VectorXd d_own = surface_distances(c, own);
  Eigen::VectorXd d_other = Eigen::VectorXd::Constant(d_own.size(), 1e300);
  if (other.num_faces() > 0) d_other = surface_distances(c, other);
  double good = 0;
  for (int f = 0; f < gt.num_faces(); ++f) good += d_own[f] <= d_other[f] ? area(f) : 0.0;
  return good / std::max(1e-300, area.sum());
}

int non_manifold_or_boundary_edges(const TriMesh& m) {
  std::map<std::pair<int, int>, int> count;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = m.F(f, c), b = m.F(f, (c + 1) % 3);
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  int bad = 0;
  for (const auto& [e, n] : count) bad += n != 2;
  return bad;
}

}  // namespace sculptor::volume
