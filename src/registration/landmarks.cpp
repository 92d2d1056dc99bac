#include "sculptor/registration/landmarks.hpp"

#include "sculptor/core/error.hpp"
#include "sculptor/core/surface_index.hpp"

namespace sculptor::registration {

std::vector<SurfaceLocation> locate_on_surface(const TriMesh& mesh, const Eigen::MatrixX3d& points) {
  SCULPTOR_CHECK(points.allFinite(), InvalidArgument, "locate_on_surface: non-finite points");
  const SurfaceIndex index(mesh);
  std::vector<SurfaceLocation> out(static_cast<size_t>(points.rows()));
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const SurfacePoint sp = index.closest_point(points.row(i).transpose());
    out[static_cast<size_t>(i)] = {sp.face, sp.bary};
  }
  return out;
}

SurfaceLocation vertex_location(const Eigen::MatrixX3i& F, int vertex) {
  for (int f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (F(f, k) == vertex) {
        SurfaceLocation loc{f, Eigen::Vector3d::Zero()};
        loc.bary(k) = 1.0;
        return loc;
      }
    }
  }
  throw InvalidArgument(fmt::format("vertex_location: vertex {} is used by no triangle", vertex));
}

Eigen::MatrixX3d evaluate_locations(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F,
                                    const std::vector<SurfaceLocation>& locations) {
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(locations.size()), 3);
  for (size_t i = 0; i < locations.size(); ++i) {
    const SurfaceLocation& loc = locations[i];
    SCULPTOR_CHECK(loc.face >= 0 && loc.face < F.rows(), InvalidArgument,
                   "evaluate_locations: location {} names triangle {} of {}", i, loc.face, F.rows());
    Eigen::RowVector3d p = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 3; ++k) p += loc.bary(k) * V.row(F(loc.face, k));
    out.row(static_cast<Eigen::Index>(i)) = p;
  }
  return out;
}

Eigen::MatrixX3d transfer_landmarks(const TriMesh& from, const Eigen::MatrixX3d& V_to,
                                    const Eigen::MatrixX3d& points) {
  SCULPTOR_CHECK(V_to.rows() == from.V.rows(), InvalidArgument,
                 "transfer_landmarks: target has {} vertices, the template {}", V_to.rows(),
                 from.V.rows());
  return evaluate_locations(V_to, from.F, locate_on_surface(from, points));
}

}  // namespace sculptor::registration
