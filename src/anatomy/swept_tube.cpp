// Swept tubes and mesh concatenation: the building blocks of the CT scene's extra structures
// (vertebrae, hyoid, neck, head rest).
#include "anatomy/geometry.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::anatomy::detail {

TriMesh swept_tube(const std::vector<Vector3d>& path, const std::vector<Eigen::Vector2d>& profile,
                   const std::vector<Eigen::Vector2d>& scale, const Vector3d& up, bool loop) {
  const int n = static_cast<int>(path.size()), m = static_cast<int>(profile.size());
  SCULPTOR_CHECK(n >= (loop ? 3 : 2) && m >= 3 && scale.size() == path.size(), InvalidArgument,
                 "swept_tube: {} path points ({} needed), {} profile points (3 needed), {} scales "
                 "(one per path point)",
                 n, loop ? 3 : 2, m, scale.size());
  std::vector<Vector3d> V;
  std::vector<Eigen::Vector3i> F;
  for (int i = 0; i < n; ++i) {
    const Vector3d prev = loop ? path[(i + n - 1) % n] : path[std::max(i - 1, 0)];
    const Vector3d next = loop ? path[(i + 1) % n] : path[std::min(i + 1, n - 1)];
    const Vector3d t = (next - prev).normalized();
    const Vector3d u0 = up - up.dot(t) * t;
    SCULPTOR_CHECK(t.allFinite() && u0.norm() > 1e-6 * up.norm(), InvalidArgument,
                   "swept_tube: path point {} has no tangent, or `up` runs along it", i);
    const Vector3d u = u0.normalized(), v = t.cross(u);
    for (const Eigen::Vector2d& q : profile)
      V.push_back(path[i] + q.x() * scale[i].x() * u + q.y() * scale[i].y() * v);
  }
  auto at = [&](int ring, int k) { return (ring % n) * m + (k % m); };
  for (int i = 0; i + 1 < (loop ? n + 1 : n); ++i)
    for (int k = 0; k < m; ++k) {
      F.emplace_back(at(i, k), at(i, k + 1), at(i + 1, k + 1));
      F.emplace_back(at(i, k), at(i + 1, k + 1), at(i + 1, k));
    }
  if (!loop) {
    const int c0 = static_cast<int>(V.size()), c1 = c0 + 1;
    V.push_back(path.front());
    V.push_back(path.back());
    for (int k = 0; k < m; ++k) {
      F.emplace_back(c0, at(0, k + 1), at(0, k));
      F.emplace_back(c1, at(n - 1, k), at(n - 1, k + 1));
    }
  }
  TriMesh out = to_mesh(V, F);
  double volume = 0;  // signed, by the divergence theorem
  for (int f = 0; f < out.num_faces(); ++f)
    volume += out.V.row(out.F(f, 0)).dot(out.V.row(out.F(f, 1)).cross(out.V.row(out.F(f, 2)))) / 6;
  if (volume < 0) out.F.col(1).swap(out.F.col(2));
  return out;
}

std::vector<Eigen::Vector2d> superellipse(int n, double exponent) {
  std::vector<Eigen::Vector2d> p;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * kPi * k / n, c = std::cos(a), s = std::sin(a);
    p.emplace_back(std::copysign(std::pow(std::abs(c), 2.0 / exponent), c),
                   std::copysign(std::pow(std::abs(s), 2.0 / exponent), s));
  }
  return p;
}


}  // namespace sculptor::anatomy::detail
