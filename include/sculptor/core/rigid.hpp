#pragma once
// The one rigid / similarity fitter: weighted Procrustes (Umeyama 1991), the rotation,
// translation and optionally the uniform scale that best map one point set onto another in the
// (weighted) least-squares sense. Registration's first step ("Procrustes rigid alignment on
// landmark correspondences"), the model fit's landmark placement and the jaw pose of a scan's
// mandible all use it.
//
//   auto T = sculptor::procrustes(template_landmarks, scan_landmarks);
//   Eigen::MatrixX3d aligned = T.apply(template_mesh.V);
//
// Written out rather than Eigen::umeyama: on 3 x N input GCC 12 (-O3, AVX-512) reports false
// -Warray-bounds inside Umeyama's inlined loads (the family of GCC bug 105593) that no local
// pragma silences; this takes N x 3 rows and has weights, the rank checks and det(R) = +1.
#include <Eigen/Core>

namespace sculptor {

// x -> s R x + t.
struct SimilarityTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double s = 1.0;

  Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return s * (R * x) + t; }
  Eigen::MatrixX3d apply(const Eigen::MatrixX3d& points) const;  // one point per row
  SimilarityTransform inverse() const;
  // (this * other)(x) = this(other(x)).
  SimilarityTransform operator*(const SimilarityTransform& other) const;
  Eigen::Matrix4d matrix() const;
};

struct ProcrustesOptions {
  bool with_scale = false;  // the paper aligns rigidly; true estimates a uniform scale too
  void validate() const {}
};

// Minimises sum_i w_i |s R source_i + t - target_i|^2 over proper rotations R (det +1).
// weights: empty = all 1; otherwise one non-negative finite weight per row with a positive sum.
// Throws InvalidArgument for fewer than 3 points, mismatched rows, non-finite input, or points
// that do not span a plane (rotation undetermined).
SimilarityTransform procrustes(const Eigen::MatrixX3d& source, const Eigen::MatrixX3d& target,
                               const Eigen::VectorXd& weights = {},
                               const ProcrustesOptions& options = {});

}  // namespace sculptor
