#include "sculptor/registration/nicp.hpp"

#include <chrono>
#include <cmath>

#include "block_system.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/core/threads.hpp"
#include "setup.hpp"

namespace sculptor::registration {

void NicpOptions::validate() const {
  SCULPTOR_CHECK(!stiffness_schedule.empty(), InvalidArgument, "nicp: stiffness_schedule is empty");
  for (double a : stiffness_schedule)
    SCULPTOR_CHECK(a > 0 && std::isfinite(a), InvalidArgument, "nicp: stiffness {} must be > 0", a);
  SCULPTOR_CHECK(gamma > 0, InvalidArgument, "nicp: gamma must be > 0");
  SCULPTOR_CHECK(landmark_weight >= 0, InvalidArgument, "nicp: landmark_weight must be >= 0");
  SCULPTOR_CHECK(max_iterations_per_stage >= 1, InvalidArgument,
                 "nicp: max_iterations_per_stage must be >= 1");
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "nicp: threads must be >= 0");
  correspondences.validate();
}

RegistrationResult register_nicp(const TriMesh& template_mesh, const TriMesh& target,
                                 const LandmarkPairs& landmarks, const NicpOptions& options) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  options.validate();
  check_registration_mesh(template_mesh, "template");
  check_registration_mesh(target, "target", options.correspondences.allow_nonmanifold_target);
  landmarks.validate(template_mesh);
  const int threads = thread_count(options.threads);
  RegistrationResult result;
  result.mesh = template_mesh;
  result.initial_alignment =
      detail::landmark_alignment(template_mesh, landmarks, options.align_landmarks);
  const Eigen::MatrixX3d V0 = result.initial_alignment.apply(template_mesh.V);
  const int n = static_cast<int>(V0.rows());
  const Eigen::MatrixX3i& F = template_mesh.F;

  std::vector<std::pair<int, int>> edges;
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) edges.emplace_back(std::min(F(f, k), F(f, (k + 1) % 3)), std::max(F(f, k), F(f, (k + 1) % 3)));
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<std::pair<int, int>> pairs = edges;
  for (const SurfaceLocation& loc : landmarks.on_template)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) pairs.emplace_back(F(loc.face, a), F(loc.face, b));
  detail::BlockSystem<4> sys(n, pairs);

  const SurfaceIndex target_index(target);
  CorrespondenceOptions copts = options.correspondences;
  copts.threads = threads;
  copts.target_to_template = false;
  const Eigen::Vector4d G2(1, 1, 1, options.gamma * options.gamma);
  auto hom = [&](int i) { return Eigen::Vector4d(V0(i, 0), V0(i, 1), V0(i, 2), 1.0); };

  Eigen::MatrixXd X(4 * n, 3);  // stacked X_i^T rows: X.block<4,3>(4i, 0) = X_i
  for (int i = 0; i < n; ++i) X.block<4, 3>(4 * i, 0) << Eigen::Matrix3d::Identity(), Eigen::RowVector3d::Zero();
  auto deform = [&](const Eigen::MatrixXd& Xs) {
    Eigen::MatrixX3d V(n, 3);
    for (int i = 0; i < n; ++i) V.row(i) = hom(i).transpose() * Xs.block<4, 3>(4 * i, 0);
    return V;
  };
  Eigen::MatrixX3d current = V0;
  const double alpha0 = options.stiffness_schedule.front();
  for (double alpha : options.stiffness_schedule) {
    const auto t_stage = Clock::now();
    StageReport report;
    report.name = fmt::format("alpha {:g}", alpha);
    report.unknowns = 12 * n;
    const double solve_before = sys.solve_seconds();
    const double beta = options.landmark_weight * alpha / alpha0;
    for (int it = 0; it < options.max_iterations_per_stage; ++it) {
      const auto t_corr = Clock::now();
      const Correspondences c = find_correspondences(current, F, target_index, {}, copts);
      report.correspondence_seconds += std::chrono::duration<double>(Clock::now() - t_corr).count();
      SCULPTOR_CHECK(c.vertex.size() >= 3, NumericalError,
                     "nicp: only {} template vertices found a scan point; are the meshes aligned?",
                     c.vertex.size());
      sys.clear();
      Eigen::MatrixXd B = Eigen::MatrixXd::Zero(4 * n, 3);
      for (const auto& [i, j] : edges) {
        const Eigen::Matrix4d g = alpha * G2.asDiagonal().toDenseMatrix();
        sys.block(i, i) += g;
        sys.block(j, j) += g;
        sys.block(i, j) -= g;
      }
      double sum = 0;
      for (size_t m = 0; m < c.vertex.size(); ++m) {
        const int i = c.vertex[m];
        const Eigen::Vector4d v = hom(i);
        sys.block(i, i) += v * v.transpose();
        B.block<4, 3>(4 * i, 0) += v * c.target_point[m].transpose();
        sum += (current.row(i).transpose() - c.target_point[m]).norm();
      }
      for (int l = 0; l < landmarks.size() && beta > 0; ++l) {
        const SurfaceLocation& loc = landmarks.on_template[static_cast<size_t>(l)];
        for (int a = 0; a < 3; ++a) {
          const int ia = F(loc.face, a);
          B.block<4, 3>(4 * ia, 0) += beta * loc.bary(a) * hom(ia) * landmarks.on_target.row(l);
          for (int b = 0; b < 3; ++b) {
            const int ib = F(loc.face, b);
            if (ia <= ib) sys.block(ia, ib) += beta * loc.bary(a) * loc.bary(b) * hom(ia) * hom(ib).transpose();
          }
        }
      }
      Eigen::MatrixXd Xn;
      SCULPTOR_CHECK(sys.solve_columns(B, Xn, 1e-9), NumericalError,
                     "nicp: the sparse solve failed (alpha {})", alpha);
      const Eigen::MatrixX3d next = deform(Xn);
      const double moved = std::sqrt((next - current).rowwise().squaredNorm().maxCoeff());
      X = Xn;
      current = next;
      report.iterations = it + 1;
      report.template_matches = static_cast<int>(c.vertex.size());
      report.mean_distance_mm = sum / static_cast<double>(c.vertex.size());
      if (moved <= options.convergence_mm) break;
    }
    SCULPTOR_CHECK(current.allFinite(), NumericalError, "nicp: non-finite vertices (alpha {})", alpha);
    report.solve_seconds = sys.solve_seconds() - solve_before;
    report.seconds = std::chrono::duration<double>(Clock::now() - t_stage).count();
    result.stages.push_back(report);
  }
  detail::finish_result(result, current, std::chrono::duration<double>(Clock::now() - t_start).count());
  return result;
}

}  // namespace sculptor::registration
