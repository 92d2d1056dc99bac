#include "setup.hpp"

#include "sculptor/core/error.hpp"

namespace sculptor::registration {

void LandmarkPairs::validate(const TriMesh& template_mesh) const {
  SCULPTOR_CHECK(on_target.rows() == static_cast<Eigen::Index>(on_template.size()), InvalidArgument,
                 "landmarks: {} template landmarks but {} scan landmarks", on_template.size(),
                 on_target.rows());
  SCULPTOR_CHECK(on_target.allFinite(), InvalidArgument, "landmarks: non-finite scan landmark");
  for (size_t i = 0; i < on_template.size(); ++i) {
    const SurfaceLocation& l = on_template[i];
    SCULPTOR_CHECK(l.face >= 0 && l.face < template_mesh.F.rows(), InvalidArgument,
                   "landmarks: template landmark {} names triangle {} of {}", i, l.face,
                   template_mesh.F.rows());
    SCULPTOR_CHECK(l.bary.allFinite() && std::abs(l.bary.sum() - 1.0) < 1e-6, InvalidArgument,
                   "landmarks: template landmark {} has barycentric weights that do not sum to 1", i);
  }
}

namespace detail {

SimilarityTransform landmark_alignment(const TriMesh& template_mesh, const LandmarkPairs& landmarks,
                                       bool enabled) {
  if (!enabled || landmarks.size() < 3) return {};
  const Eigen::MatrixX3d src =
      evaluate_locations(template_mesh.V, template_mesh.F, landmarks.on_template);
  return procrustes(src, landmarks.on_target);
}

void finish_result(RegistrationResult& result, const Eigen::MatrixX3d& V, double seconds) {
  result.mesh.V = V;
  result.mesh.N.resize(0, 3);
  result.mesh.F_n.resize(0, 3);
  result.seconds = seconds;
}

}  // namespace detail
}  // namespace sculptor::registration
