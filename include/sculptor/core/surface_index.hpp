#pragma once
// Closest-point queries on a triangle mesh for registration: the exact closest point of the
// surface (a TriangleBvh) with the interpolated vertex normal there and whether it lies on the
// rim of a hole, plus the mesh's vertex normals, boundary vertices and boundary edges. And a
// nearest-neighbour index over a point set (nanoflann kd-tree). Queries are const and safe from
// many threads.
#include <Eigen/Core>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/core/triangle_bvh.hpp"

namespace sculptor {

// Nearest-neighbour index over a point set.
class PointIndex {
 public:
  explicit PointIndex(const Eigen::MatrixX3d& points);
  ~PointIndex();
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;
  int nearest(const Eigen::Vector3d& p, double* squared_distance = nullptr) const;
  // k nearest (fewer when the set is smaller), nearest first.
  void knn(const Eigen::Vector3d& p, int k, std::vector<int>& indices,
           std::vector<double>& squared_distances) const;
  const Eigen::MatrixX3d& points() const { return P_; }

 private:
  struct Tree;
  Eigen::MatrixX3d P_;
  std::unique_ptr<Tree> tree_;
};

struct SurfacePoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // interpolated vertex normal, unit
  int face = -1;
  Eigen::Vector3d bary = Eigen::Vector3d::Zero();  // of point in face
  double distance = 0.0;
  bool on_boundary = false;  // on a boundary edge or vertex of an open surface (a hole's rim)
};

class SurfaceIndex {
 public:
  explicit SurfaceIndex(const TriMesh& mesh);
  ~SurfaceIndex();
  SurfaceIndex(const SurfaceIndex&) = delete;
  SurfaceIndex& operator=(const SurfaceIndex&) = delete;

  // The exact closest point of the surface (any triangle shapes and sizes).
  SurfacePoint closest_point(const Eigen::Vector3d& p) const;
  // Nearest vertex and its squared distance (its kd-tree is built on the first call).
  int nearest_vertex(const Eigen::Vector3d& p, double* squared_distance = nullptr) const;

  const Eigen::MatrixX3d& vertices() const { return V_; }
  const Eigen::MatrixX3i& faces() const { return F_; }
  const Eigen::MatrixX3d& vertex_normals() const { return N_; }
  const std::vector<bool>& boundary() const { return boundary_; }
  // Edges (a < b) used by one triangle only; found on the first call and kept (registrations
  // ask for them at every correspondence update).
  const std::vector<std::pair<int, int>>& boundary_edges() const;

 private:
  Eigen::MatrixX3d V_;
  Eigen::MatrixX3i F_;
  Eigen::MatrixX3d N_;
  std::vector<bool> boundary_;
  TriangleBvh bvh_;
  mutable std::once_flag vertex_index_once_;
  mutable std::unique_ptr<PointIndex> vertex_index_;
  mutable std::once_flag boundary_edges_once_;
  mutable std::vector<std::pair<int, int>> boundary_edges_;
};

}  // namespace sculptor
