#include "sculptor/registration/laplacian_registration.hpp"

#include <chrono>
#include <cmath>

#include "block_system.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/core/threads.hpp"
#include "sculptor/registration/embedded_deformation.hpp"
#include "setup.hpp"

namespace sculptor::registration {

LaplacianRegistrationOptions LaplacianRegistrationOptions::refined() {
  LaplacianRegistrationOptions o;
  o.embedded_spacing_mm = {50.0, 20.0, 8.0};
  o.embedded_lambda_l = 0.3;
  o.stiffness_schedule = {100.0, 10.0, 1.0, 0.1};
  return o;
}

LaplacianRegistrationOptions LaplacianRegistrationOptions::after_prior() {
  LaplacianRegistrationOptions o = refined();
  o.iterations_per_stage = 5;
  o.align_landmarks = false;
  return o;
}

void LaplacianRegistrationOptions::validate() const {
  SCULPTOR_CHECK(lambda_d >= 0 && lambda_d <= 1, InvalidArgument,
                 "laplacian registration: lambda_d {} outside [0, 1]", lambda_d);
  SCULPTOR_CHECK(lambda_l >= 0 && std::isfinite(lambda_l), InvalidArgument,
                 "laplacian registration: lambda_l must be >= 0");
  SCULPTOR_CHECK(lambda_lap > 0 && std::isfinite(lambda_lap), InvalidArgument,
                 "laplacian registration: lambda_lap must be > 0");
  SCULPTOR_CHECK(!stiffness_schedule.empty(), InvalidArgument,
                 "laplacian registration: stiffness_schedule is empty");
  for (double s : stiffness_schedule)
    SCULPTOR_CHECK(s > 0 && std::isfinite(s), InvalidArgument,
                   "laplacian registration: stiffness factor {} must be > 0", s);
  SCULPTOR_CHECK(iterations_per_stage >= 1, InvalidArgument,
                 "laplacian registration: iterations_per_stage must be >= 1");
  SCULPTOR_CHECK(threads >= 0, InvalidArgument, "laplacian registration: threads must be >= 0");
  correspondences.validate();
}

namespace {

using Block = Eigen::Matrix3d;

class FaceProblem {
 public:
  FaceProblem(const Eigen::MatrixX3d& X0, const Eigen::MatrixX3i& F, const LandmarkPairs& lm,
              const LaplacianRegistrationOptions& o)
      : X0_(X0), F_(F), lm_(lm), o_(o) {
    const int n = static_cast<int>(X0.rows());
    const Eigen::SparseMatrix<double> L = uniform_laplacian(F, n);
    LtL_ = Eigen::SparseMatrix<double>(L.transpose() * L);
    std::vector<std::pair<int, int>> pairs;
    for (int k = 0; k < LtL_.outerSize(); ++k)
      for (Eigen::SparseMatrix<double>::InnerIterator it(LtL_, k); it; ++it)
        pairs.emplace_back(static_cast<int>(it.row()), static_cast<int>(it.col()));
    for (const SurfaceLocation& loc : lm.on_template)
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) pairs.emplace_back(F(loc.face, a), F(loc.face, b));
    sys_ = std::make_unique<detail::BlockSystem<3>>(n, pairs, o.separable_preconditioner);
    D_ = Eigen::MatrixX3d::Zero(n, 3);
  }

  struct Energy {
    double data = 0, landmark = 0, lap = 0;
    double total() const { return data + landmark + lap; }
  };

  Eigen::MatrixX3d positions(const Eigen::MatrixX3d& D) const { return X0_ + D; }
  const Eigen::MatrixX3d& displacement() const { return D_; }
  void set_displacement(const Eigen::MatrixX3d& D) { D_ = D; }
  int unknowns() const { return static_cast<int>(D_.size()); }
  double solve_seconds() const { return sys_->solve_seconds(); }

  Energy evaluate(const Eigen::MatrixX3d& D, const Correspondences& c, double lambda_lap, bool build) {
    Energy E;
    if (build) sys_->clear();
    const Eigen::MatrixX3d X = X0_ + D;
    const double nf = std::max<size_t>(1, c.vertex.size());
    const double nb = std::max<size_t>(1, c.back_face.size());
    const double ld = o_.lambda_d;
    auto add_point = [&](int i, const Eigen::Vector3d& r, const Eigen::Matrix3d& M) {
      sys_->block(i, i) += M;
      sys_->rhs().segment<3>(3 * i) -= M * r;
    };
    for (size_t m = 0; m < c.vertex.size(); ++m) {
      const int i = c.vertex[m];
      const Eigen::Vector3d r = X.row(i).transpose() - c.target_point[m];
      const Eigen::Vector3d& n = c.target_normal[m];
      const double a = ld / nf, b = (1 - ld) / nf, nr = n.dot(r);
      E.data += a * r.squaredNorm() + b * nr * nr;
      if (build) add_point(i, r, a * Eigen::Matrix3d::Identity() + b * n * n.transpose());
    }
    for (size_t m = 0; m < c.back_face.size(); ++m) {
      const int f = c.back_face[m];
      const Eigen::Vector3d& bary = c.back_bary[m];
      Eigen::Vector3d r = -c.back_point[m];
      int main_corner = 0;
      for (int k = 0; k < 3; ++k) {
        r += bary(k) * X.row(F_(f, k)).transpose();
        if (bary(k) > bary(main_corner)) main_corner = k;
      }
      const Eigen::Vector3d& n = c.back_normal[m];
      const double a = ld / nb, b = (1 - ld) / nb, nr = n.dot(r);
      E.data += a * r.squaredNorm() + b * nr * nr;
      // Jacobian of the main corner only, as in the embedded deformation.
      if (build) add_point(F_(f, main_corner), r, a * Eigen::Matrix3d::Identity() + b * n * n.transpose());
    }
    for (int l = 0; l < lm_.size(); ++l) {
      const SurfaceLocation& loc = lm_.on_template[static_cast<size_t>(l)];
      Eigen::Vector3d r = -lm_.on_target.row(l).transpose();
      for (int k = 0; k < 3; ++k) r += loc.bary(k) * X.row(F_(loc.face, k)).transpose();
      E.landmark += o_.lambda_l * r.squaredNorm();
      if (!build) continue;
      for (int a = 0; a < 3; ++a) {
        const int ia = F_(loc.face, a);
        sys_->rhs().segment<3>(3 * ia) -= o_.lambda_l * loc.bary(a) * r;
        for (int b = 0; b < 3; ++b) {
          const int ib = F_(loc.face, b);
          if (ia <= ib) sys_->block(ia, ib) += o_.lambda_l * loc.bary(a) * loc.bary(b) * Block::Identity();
        }
      }
    }
    // E_lap = w |L D|^2 = w tr(D^T LtL D).
    const double w = lambda_lap / static_cast<double>(X0_.rows());
    const Eigen::MatrixX3d G = LtL_ * D;
    E.lap = w * (D.array() * G.array()).sum();
    if (build) {
      for (int i = 0; i < D.rows(); ++i) sys_->rhs().segment<3>(3 * i) -= w * G.row(i).transpose();
      for (int k = 0; k < LtL_.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(LtL_, k); it; ++it)
          if (it.row() <= it.col())
            sys_->block(static_cast<int>(it.row()), static_cast<int>(it.col())) += w * it.value() * Block::Identity();
    }
    return E;
  }

  std::pair<Energy, Energy> step(const Correspondences& c, double lambda_lap) {
    const Energy e0 = evaluate(D_, c, lambda_lap, true);
    Eigen::VectorXd delta;
    for (int attempt = 0; attempt < 8; ++attempt) {
      SCULPTOR_CHECK(sys_->solve(mu_, 1e-9, delta, true), NumericalError,
                     "laplacian registration: the sparse solve failed ({} unknowns)", D_.size());
      Eigen::MatrixX3d trial = D_;
      for (int i = 0; i < trial.rows(); ++i) trial.row(i) += delta.segment<3>(3 * i).transpose();
      const Energy e1 = evaluate(trial, c, lambda_lap, false);
      if (e1.total() <= e0.total()) {
        D_ = trial;
        mu_ = std::max(1e-10, mu_ / 3.0);
        return {e0, e1};
      }
      mu_ = std::max(mu_ * 8.0, 1e-6);
    }
    return {e0, e0};
  }

 private:
  const Eigen::MatrixX3d& X0_;
  const Eigen::MatrixX3i& F_;
  const LandmarkPairs& lm_;
  const LaplacianRegistrationOptions& o_;
  Eigen::SparseMatrix<double> LtL_;
  std::unique_ptr<detail::BlockSystem<3>> sys_;
  Eigen::MatrixX3d D_;
  double mu_ = 0.0;  // the problem is quadratic: plain Gauss-Newton unless a step fails
};

}  // namespace

RegistrationResult register_laplacian(const TriMesh& template_mesh, const TriMesh& target,
                                      const LandmarkPairs& landmarks,
                                      const LaplacianRegistrationOptions& options) {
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
  Eigen::MatrixX3d X0 = result.initial_alignment.apply(template_mesh.V);
  SCULPTOR_CHECK(options.fold_reference.size() == 0 || options.fold_reference.rows() == template_mesh.V.rows(),
                 InvalidArgument, "laplacian registration: fold_reference has {} rows, the template {} vertices",
                 options.fold_reference.rows(), template_mesh.V.rows());
  // the fold guard's reference
  const Eigen::MatrixX3d X_aligned =
      options.fold_reference.size() == 0 ? X0 : result.initial_alignment.apply(options.fold_reference);
  if (!options.embedded_spacing_mm.empty()) {
    EmbeddedDeformationOptions ed;
    ed.node_spacing_mm = options.embedded_spacing_mm;
    ed.lambda_d = options.lambda_d;
    ed.lambda_l = options.embedded_lambda_l >= 0 ? options.embedded_lambda_l : options.lambda_l;
    ed.align_landmarks = false;
    if (options.embedded_iterations >= 1) ed.iterations_per_stage = options.embedded_iterations;
    ed.correspondences = options.correspondences;
    ed.repair_folds = options.repair_folds;
    ed.fold_repair = options.fold_repair;
    ed.fold_reference = X_aligned;  // the ED stages run on the aligned template (identity alignment)
    ed.threads = threads;
    ed.separable_preconditioner = options.separable_preconditioner;
    TriMesh aligned = template_mesh;
    aligned.V = X0;
    const RegistrationResult pre = register_embedded_deformation(aligned, target, landmarks, ed);
    X0 = pre.mesh.V;
    for (const StageReport& st : pre.stages) result.stages.push_back(st);
  }
  const SurfaceIndex target_index(target);
  const std::vector<int> samples = sample_target_vertices(
      static_cast<int>(target.V.rows()), options.correspondences.max_target_samples);
  CorrespondenceOptions copts = options.correspondences;
  copts.threads = threads;
  FaceProblem problem(X0, template_mesh.F, landmarks, options);
  Eigen::MatrixX3d current = X0;
  for (double factor : options.stiffness_schedule) {
    const auto t_stage = Clock::now();
    const double lambda_lap = options.lambda_lap * factor;
    StageReport report;
    report.name = fmt::format("lambda_lap {:g}", lambda_lap);
    report.unknowns = problem.unknowns();
    const double solve_before = problem.solve_seconds();
    for (int it = 0; it < options.iterations_per_stage; ++it) {
      const auto t_corr = Clock::now();
      const Correspondences c =
          find_correspondences(current, template_mesh.F, target_index, samples, copts);
      report.correspondence_seconds += std::chrono::duration<double>(Clock::now() - t_corr).count();
      SCULPTOR_CHECK(c.vertex.size() >= 3, NumericalError,
                     "laplacian registration: only {} template vertices found a scan point within "
                     "{} mm; are the meshes aligned and in the same units?",
                     c.vertex.size(), copts.max_distance_mm);
      const auto [e0, e1] = problem.step(c, lambda_lap);
      if (it == 0) report.energy_start = e0.total();
      report.energy_end = e1.total();
      report.data_energy = e1.data;
      report.landmark_energy = e1.landmark;
      report.regularisation_energy = e1.lap;
      report.template_matches = static_cast<int>(c.vertex.size());
      report.scan_matches = static_cast<int>(c.back_face.size());
      report.mean_distance_mm = mean_match_distance(current, c);
      report.iterations = it + 1;
      const Eigen::MatrixX3d next = problem.positions(problem.displacement());
      const double moved = std::sqrt((next - current).rowwise().squaredNorm().maxCoeff());
      current = next;
      if (moved <= options.convergence_mm) break;
    }
    SCULPTOR_CHECK(current.allFinite(), NumericalError,
                   "laplacian registration: non-finite vertices after stage {}", report.name);
    if (options.repair_folds) {
      const FlipRepairReport fr = repair_flips(current, X_aligned, template_mesh.F, options.fold_repair);
      report.folds_repaired = fr.bad_before;
      report.folds_left = fr.bad_after;
      if (fr.bad_before > 0) problem.set_displacement(current - X0);
    }
    report.seconds = std::chrono::duration<double>(Clock::now() - t_stage).count();
    report.solve_seconds = problem.solve_seconds() - solve_before;
    result.stages.push_back(report);
  }
  detail::finish_result(result, current, std::chrono::duration<double>(Clock::now() - t_start).count());
  return result;
}

}  // namespace sculptor::registration
