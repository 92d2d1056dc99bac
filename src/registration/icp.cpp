#include "sculptor/registration/icp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/core/threads.hpp"

namespace sculptor::registration {

void IcpOptions::validate() const {
  SCULPTOR_CHECK(max_iterations >= 1, InvalidArgument, "icp: max_iterations must be >= 1");
  SCULPTOR_CHECK(trim_fraction > 0 && trim_fraction <= 1, InvalidArgument,
                 "icp: trim_fraction {} outside (0, 1]", trim_fraction);
  SCULPTOR_CHECK(max_distance_mm > 0, InvalidArgument, "icp: max_distance_mm must be > 0");
  SCULPTOR_CHECK(max_normal_angle_deg > 0 && max_normal_angle_deg <= 180, InvalidArgument,
                 "icp: max_normal_angle_deg {} outside (0, 180]", max_normal_angle_deg);
  SCULPTOR_CHECK(convergence_mm >= 0, InvalidArgument, "icp: convergence_mm must be >= 0");
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "icp: threads must be >= 0");
}

namespace {
struct Match {
  Eigen::Vector3d p, q, n;  // transformed source point, target point, target normal
  double d2 = 0;
};
}  // namespace

IcpResult icp(const TriMesh& source, const TriMesh& target, const IcpOptions& options,
              const SimilarityTransform& initial) {
  options.validate();
  SCULPTOR_CHECK(source.V.rows() >= 3, InvalidArgument, "icp: source has {} points, need >= 3",
                 source.V.rows());
  SCULPTOR_CHECK(source.V.allFinite(), InvalidArgument, "icp: source has non-finite points");
  const bool use_normals = options.max_normal_angle_deg < 180.0;
  SCULPTOR_CHECK(!use_normals || source.F.rows() > 0, InvalidArgument,
                 "icp: the normal test needs source triangles");
  const SurfaceIndex index(target);
  return icp(source.V, use_normals ? per_vertex_normals(source.V, source.F) : Eigen::MatrixX3d(), index, options,
             initial);
}

IcpResult icp(const Eigen::MatrixX3d& source, const Eigen::MatrixX3d& src_normals, const SurfaceIndex& index,
              const IcpOptions& options, const SimilarityTransform& initial) {
  options.validate();
  SCULPTOR_CHECK(source.rows() >= 3 && source.allFinite(), InvalidArgument,
                 "icp: source has {} points (need >= 3, finite)", source.rows());
  const bool use_normals = options.max_normal_angle_deg < 180.0;
  SCULPTOR_CHECK(!use_normals || src_normals.rows() == source.rows(), InvalidArgument,
                 "icp: the normal test needs one normal per source point ({} for {})", src_normals.rows(),
                 source.rows());
  const double cos_max = std::cos(options.max_normal_angle_deg * std::numbers::pi / 180.0);
  const int threads = thread_count(options.threads);
  const auto n = static_cast<int>(source.rows());

  IcpResult result;
  result.transform = initial;
  std::vector<Match> matches(static_cast<size_t>(n));
  std::vector<char> valid(static_cast<size_t>(n));
  for (int it = 0; it < options.max_iterations; ++it) {
    const SimilarityTransform& T = result.transform;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int i = 0; i < n; ++i) {
      Match& m = matches[static_cast<size_t>(i)];
      m.p = T.apply(Eigen::Vector3d(source.row(i).transpose()));
      const SurfacePoint sp = index.closest_point(m.p);
      m.q = sp.point;
      m.n = sp.normal;
      m.d2 = sp.distance * sp.distance;
      bool ok = sp.distance <= options.max_distance_mm && !(options.reject_boundary && sp.on_boundary);
      if (ok && use_normals) {
        const Eigen::Vector3d ns = T.R * src_normals.row(i).transpose();
        ok = ns.dot(sp.normal) >= cos_max;
      }
      valid[static_cast<size_t>(i)] = ok ? 1 : 0;
    }
    std::vector<int> kept;
    for (int i = 0; i < n; ++i)
      if (valid[static_cast<size_t>(i)]) kept.push_back(i);
    SCULPTOR_CHECK(kept.size() >= 6, NumericalError,
                   "icp: only {} of {} points found a match at iteration {} (the surfaces are "
                   "too far apart; align them with landmarks first)",
                   kept.size(), n, it);
    const auto keep = std::max<size_t>(6, static_cast<size_t>(std::ceil(options.trim_fraction * static_cast<double>(kept.size()))));
    if (keep < kept.size()) {
      std::nth_element(kept.begin(), kept.begin() + static_cast<long>(keep), kept.end(),
                       [&](int a, int b) { return matches[static_cast<size_t>(a)].d2 < matches[static_cast<size_t>(b)].d2; });
      kept.resize(keep);
    }
    double sum_d2 = 0;
    for (int i : kept) sum_d2 += matches[static_cast<size_t>(i)].d2;
    result.rms_mm = std::sqrt(sum_d2 / static_cast<double>(kept.size()));
    result.rms_history_mm.push_back(result.rms_mm);
    result.iterations = it + 1;

    SimilarityTransform step;
    if (!options.point_to_plane) {
      Eigen::MatrixX3d P(static_cast<Eigen::Index>(kept.size()), 3), Q(P.rows(), 3);
      for (size_t k = 0; k < kept.size(); ++k) {
        P.row(static_cast<Eigen::Index>(k)) = matches[static_cast<size_t>(kept[k])].p.transpose();
        Q.row(static_cast<Eigen::Index>(k)) = matches[static_cast<size_t>(kept[k])].q.transpose();
      }
      step = procrustes(P, Q, {}, {.with_scale = options.with_scale});
    } else {
      // Linearised about the centroid c of the kept points: p' = (1 + ds)(p - c + w x (p - c)) + c + dt.
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int i : kept) c += matches[static_cast<size_t>(i)].p;
      c /= static_cast<double>(kept.size());
      Eigen::Matrix<double, 7, 7> H = Eigen::Matrix<double, 7, 7>::Zero();
      Eigen::Matrix<double, 7, 1> g = Eigen::Matrix<double, 7, 1>::Zero();
      for (int i : kept) {
        const Match& m = matches[static_cast<size_t>(i)];
        const Eigen::Vector3d x = m.p - c;
        Eigen::Matrix<double, 7, 1> J;
        J.head<3>() = x.cross(m.n);
        J.segment<3>(3) = m.n;
        J(6) = options.with_scale ? m.n.dot(x) : 0.0;
        const double r = m.n.dot(m.p - m.q);
        H += J * J.transpose();
        g += J * r;
      }
      H.diagonal().array() += 1e-9 * (1.0 + H.diagonal().maxCoeff());
      if (!options.with_scale) H(6, 6) = 1.0;
      const Eigen::Matrix<double, 7, 1> delta = -H.ldlt().solve(g);
      SCULPTOR_CHECK(delta.allFinite(), NumericalError, "icp: the point-to-plane step is not finite");
      const Eigen::Vector3d w = delta.head<3>();
      const double angle = w.norm();
      step.R = angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix()
                         : Eigen::Matrix3d::Identity();
      step.s = 1.0 + delta(6);
      step.t = c + delta.segment<3>(3) - step.s * (step.R * c);
    }
    result.transform = step * result.transform;
    double max_move = 0;
    for (int i : kept) {
      const Match& m = matches[static_cast<size_t>(i)];
      max_move = std::max(max_move, (step.apply(m.p) - m.p).norm());
    }
    if (max_move <= options.convergence_mm) break;
  }
  return result;
}

}  // namespace sculptor::registration
