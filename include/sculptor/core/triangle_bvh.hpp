#pragma once
// Bounding-volume hierarchy over the triangles of a mesh: the exact closest point, and an exact
// inside test for closed, outward-oriented meshes (a union of them may overlap, e.g. a mandible
// and a maxilla, or teeth inside bone).
//
// Inside test: the winding number of a closed oriented surface at p equals the signed number of
// crossings of any ray from p (+1 where the ray leaves through a triangle facing along it,
// -1 where it enters). A point is inside when the winding number is >= 1. Three rays in fixed,
// generic directions are cast and the majority decides, so a ray that grazes an edge or vertex
// (counted twice or not at all) cannot flip the answer alone.
#include <Eigen/Core>
#include <limits>
#include <vector>

namespace sculptor {

class TriangleBvh {
 public:
  // V [n,3], F [m,3] (counter-clockwise = outward). Copies the geometry.
  TriangleBvh(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F);

  struct Closest {
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    Eigen::Vector3d bary = Eigen::Vector3d::Zero();  // of point in triangle `face`
    int face = -1;                                   // -1: nothing within max_distance
    double distance = std::numeric_limits<double>::infinity();
  };
  // Closest point of the surface to p, searched within max_distance.
  Closest closest_point(const Eigen::Vector3d& p,
                        double max_distance = std::numeric_limits<double>::infinity()) const;
  // Signed ray crossings from p along dir (the winding number of a closed oriented mesh).
  int winding_number(const Eigen::Vector3d& p, const Eigen::Vector3d& dir) const;
  // Inside the closed surface(s): winding number >= 1 along at least two of three rays.
  bool inside(const Eigen::Vector3d& p) const;

  // New positions of the same vertices (same triangles): the boxes are recomputed bottom-up,
  // the tree kept (O(n), no allocation; queries stay exact, only looser boxes can slow them).
  void refit(const Eigen::MatrixX3d& V);

  int num_triangles() const { return static_cast<int>(F_.rows()); }

 private:
  struct Node {
    Eigen::Vector3d lo, hi;
    int left = -1, right = -1;  // children; -1 for a leaf
    int first = 0, count = 0;   // leaf: tri_[first, first + count)
  };
  int build(int first, int count, std::vector<Eigen::Vector3d>& centroids);
  Eigen::MatrixX3d V_;
  Eigen::MatrixX3i F_;
  std::vector<int> tri_;
  std::vector<Node> nodes_;
};

}  // namespace sculptor
