#include "sculptor/registration/shape_prior.hpp"

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/pca.hpp"
#include "sculptor/core/surface_index.hpp"
#include "sculptor/core/threads.hpp"
#include "setup.hpp"

namespace sculptor::registration {

void ShapePrior::validate(int num_vertices) const {
  SCULPTOR_CHECK(mean.size() == 3 * static_cast<Eigen::Index>(num_vertices), InvalidArgument,
                 "shape prior: mean has {} coordinates, the template {} vertices", mean.size(),
                 num_vertices);
  SCULPTOR_CHECK(basis.rows() == mean.size() && basis.cols() >= 1, InvalidArgument,
                 "shape prior: basis is {} x {}, expected {} rows and >= 1 column", basis.rows(),
                 basis.cols(), mean.size());
  SCULPTOR_CHECK(mean.allFinite() && basis.allFinite(), InvalidArgument,
                 "shape prior: non-finite mean or basis");
}

ShapePrior build_shape_prior(const std::vector<Eigen::MatrixX3d>& shapes, int max_components,
                             double variance_kept) {
  SCULPTOR_CHECK(shapes.size() >= 2, InvalidArgument, "shape prior: {} shapes, need >= 2",
                 shapes.size());
  SCULPTOR_CHECK(max_components >= 1, InvalidArgument, "shape prior: max_components must be >= 1");
  SCULPTOR_CHECK(variance_kept > 0 && variance_kept <= 1, InvalidArgument,
                 "shape prior: variance_kept {} outside (0, 1]", variance_kept);
  const Eigen::Index n = shapes[0].rows();
  const Eigen::Index m = static_cast<Eigen::Index>(shapes.size());
  Eigen::MatrixXd X(m, 3 * n);  // one shape per row, xyz interleaved
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::MatrixX3d& s = shapes[static_cast<size_t>(j)];
    SCULPTOR_CHECK(s.rows() == n && s.allFinite(), InvalidArgument,
                   "shape prior: shape {} has {} vertices (expected {}) or non-finite values", j,
                   s.rows(), n);
    for (Eigen::Index i = 0; i < n; ++i) X.block<1, 3>(j, 3 * i) = s.row(i);
  }
  const Pca all = pca(X, static_cast<int>(std::min<Eigen::Index>(max_components, m - 1)), true);
  // Components kept until variance_kept of the total is explained; those below round-off of
  // the largest (1e-12 of its variance, the Gram matrix's precision) are not variation.
  int k = 0;
  double kept = 0;
  while (k < all.variance.size() && all.variance(k) > 1e-12 * all.variance(0) &&
         (all.total_variance <= 0 || kept / all.total_variance < variance_kept)) {
    kept += all.variance(k);
    ++k;
  }
  SCULPTOR_CHECK(k >= 1, InvalidArgument, "shape prior: the shapes do not vary");
  ShapePrior p;
  p.mean = all.mean;
  p.basis = all.components.leftCols(k) * all.variance.head(k).cwiseSqrt().asDiagonal();
  return p;
}

std::vector<double> bone_schedule_after_prior(bool maxilla) {
  return maxilla ? std::vector<double>{5.0} : std::vector<double>{5.0, 2.0};
}

void ShapePriorFitOptions::validate() const {
  SCULPTOR_CHECK(iterations >= 1, InvalidArgument, "shape prior fit: iterations must be >= 1");
  SCULPTOR_CHECK(lambda_d >= 0 && lambda_d <= 1, InvalidArgument,
                 "shape prior fit: lambda_d {} outside [0, 1]", lambda_d);
  SCULPTOR_CHECK(lambda_l >= 0 && std::isfinite(lambda_l), InvalidArgument,
                 "shape prior fit: lambda_l must be >= 0");
  SCULPTOR_CHECK(lambda_shape > 0 && std::isfinite(lambda_shape), InvalidArgument,
                 "shape prior fit: lambda_shape must be > 0");
  correspondences.validate();
}

ShapePriorFit fit_shape_prior(const TriMesh& template_mesh, const ShapePrior& prior,
                              const TriMesh& target, const LandmarkPairs& landmarks,
                              const ShapePriorFitOptions& options) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  options.validate();
  check_registration_mesh(template_mesh, "template");
  check_registration_mesh(target, "target", options.correspondences.allow_nonmanifold_target);
  landmarks.validate(template_mesh);
  const int n = static_cast<int>(template_mesh.V.rows());
  prior.validate(n);
  const int K = prior.components();
  const Eigen::MatrixX3i& F = template_mesh.F;

  auto shape = [&](const Eigen::VectorXd& c) {
    const Eigen::VectorXd v = prior.mean + prior.basis * c;
    Eigen::MatrixX3d S(n, 3);
    for (int i = 0; i < n; ++i) S.row(i) = v.segment<3>(3 * i).transpose();
    return S;
  };

  ShapePriorFit fit;
  fit.coefficients = Eigen::VectorXd::Zero(K);
  TriMesh mean_mesh = template_mesh;
  mean_mesh.V = shape(fit.coefficients);
  fit.alignment = detail::landmark_alignment(mean_mesh, landmarks, options.align_landmarks);

  const SurfaceIndex target_index(target);
  const std::vector<int> samples = sample_target_vertices(
      static_cast<int>(target.V.rows()), options.correspondences.max_target_samples);
  CorrespondenceOptions copts = options.correspondences;
  copts.threads = thread_count(options.threads);
  const double ld = options.lambda_d;

  Eigen::MatrixX3d current = fit.alignment.apply(mean_mesh.V);
  for (int it = 0; it < options.iterations; ++it) {
    const Correspondences c = find_correspondences(current, F, target_index, samples, copts);
    SCULPTOR_CHECK(
        c.vertex.size() >= 3, NumericalError,
        "shape prior fit: only {} template vertices found a scan point within {} mm; are "
        "the meshes aligned and in the same units?",
        c.vertex.size(), copts.max_distance_mm);
    fit.mean_distance_mm = mean_match_distance(current, c);
    const Eigen::Matrix3d sR = fit.alignment.s * fit.alignment.R;
    // r(c) = A c + b per term; normal equations H c = -g.
    Eigen::MatrixXd H = options.lambda_shape * Eigen::MatrixXd::Identity(K, K);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(K);
    Eigen::Matrix<double, 3, Eigen::Dynamic> A(3, K);
    auto add = [&](const Eigen::Matrix3d& M, const Eigen::Vector3d& b) {
      const Eigen::Matrix<double, 3, Eigen::Dynamic> MA = M * A;
      H.noalias() += A.transpose() * MA;
      g.noalias() += MA.transpose() * b;
    };
    auto point_terms = [&](int face, const Eigen::Vector3d& bary, const Eigen::Vector3d& y) {
      A.setZero();
      Eigen::Vector3d b = fit.alignment.t - y;
      for (int k = 0; k < 3; ++k) {
        const int v = F(face, k);
        A.noalias() += bary(k) * (sR * prior.basis.middleRows<3>(3 * v));
        b += bary(k) * (sR * prior.mean.segment<3>(3 * v));
      }
      return b;
    };
    const double nf = static_cast<double>(std::max<size_t>(1, c.vertex.size()));
    const double nb = static_cast<double>(std::max<size_t>(1, c.back_face.size()));
    for (size_t m = 0; m < c.vertex.size(); ++m) {
      const int v = c.vertex[m];
      A.noalias() = sR * prior.basis.middleRows<3>(3 * v);
      const Eigen::Vector3d b =
          sR * prior.mean.segment<3>(3 * v) + fit.alignment.t - c.target_point[m];
      const Eigen::Vector3d& nn = c.target_normal[m];
      add(ld / nf * Eigen::Matrix3d::Identity() + (1 - ld) / nf * nn * nn.transpose(), b);
    }
    for (size_t m = 0; m < c.back_face.size(); ++m) {
      const Eigen::Vector3d b = point_terms(c.back_face[m], c.back_bary[m], c.back_point[m]);
      const Eigen::Vector3d& nn = c.back_normal[m];
      add(ld / nb * Eigen::Matrix3d::Identity() + (1 - ld) / nb * nn * nn.transpose(), b);
    }
    for (int l = 0; l < landmarks.size(); ++l) {
      const SurfaceLocation& loc = landmarks.on_template[static_cast<size_t>(l)];
      const Eigen::Vector3d b =
          point_terms(loc.face, loc.bary, landmarks.on_target.row(l).transpose());
      add(options.lambda_l * Eigen::Matrix3d::Identity(), b);
    }
    fit.coefficients = H.ldlt().solve(-g);
    SCULPTOR_CHECK(fit.coefficients.allFinite(), NumericalError,
                   "shape prior fit: the coefficient solve failed ({} components)", K);
    const Eigen::MatrixX3d S = shape(fit.coefficients);
    if (options.refine_alignment) {
      // Rigid T from the fitted shape to the matched scan points and the landmarks, weighted
      // as in the energy.
      const Eigen::Index nm = static_cast<Eigen::Index>(c.vertex.size());
      const Eigen::Index nl = landmarks.size();
      Eigen::MatrixX3d src(nm + nl, 3), dst(nm + nl, 3);
      Eigen::VectorXd w(nm + nl);
      for (Eigen::Index m = 0; m < nm; ++m) {
        src.row(m) = S.row(c.vertex[static_cast<size_t>(m)]);
        dst.row(m) = c.target_point[static_cast<size_t>(m)].transpose();
        w(m) = 1.0 / nf;
      }
      if (nl > 0) {
        src.bottomRows(nl) = evaluate_locations(S, F, landmarks.on_template);
        dst.bottomRows(nl) = landmarks.on_target;
        w.tail(nl).setConstant(options.lambda_l);
      }
      fit.alignment = procrustes(src, dst, w);
    }
    const Eigen::MatrixX3d next = fit.alignment.apply(S);
    const double moved = std::sqrt((next - current).rowwise().squaredNorm().maxCoeff());
    current = next;
    fit.iterations = it + 1;
    if (moved <= options.convergence_mm) break;
  }
  fit.mesh = template_mesh;
  fit.mesh.V = shape(fit.coefficients);
  if (options.repair_folds)
    fit.folds_repaired =
        repair_flips(fit.mesh.V, template_mesh.V, F, options.fold_repair).bad_before;
  fit.mesh.N.resize(0, 3);
  fit.mesh.F_n.resize(0, 3);
  SCULPTOR_CHECK(fit.mesh.V.allFinite(), NumericalError, "shape prior fit: non-finite vertices");
  fit.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return fit;
}

}  // namespace sculptor::registration
