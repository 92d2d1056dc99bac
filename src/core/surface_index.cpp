#include "sculptor/core/surface_index.hpp"

#include <algorithm>
#include <nanoflann.hpp>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor {

struct PointIndex::Tree {
  explicit Tree(const Eigen::MatrixX3d& P) : kd(3, std::cref(P), 16) {}
  nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixX3d, 3> kd;
};

PointIndex::PointIndex(const Eigen::MatrixX3d& points) : P_(points) {
  SCULPTOR_CHECK(P_.rows() > 0, InvalidArgument, "point index: empty point set");
  SCULPTOR_CHECK(P_.allFinite(), InvalidArgument, "point index: non-finite coordinates");
  tree_ = std::make_unique<Tree>(P_);
}
PointIndex::~PointIndex() = default;

int PointIndex::nearest(const Eigen::Vector3d& p, double* squared_distance) const {
  Eigen::Index idx = 0;
  double d2 = 0;
  tree_->kd.index->knnSearch(p.data(), 1, &idx, &d2);
  if (squared_distance) *squared_distance = d2;
  return static_cast<int>(idx);
}

void PointIndex::knn(const Eigen::Vector3d& p, int k, std::vector<int>& indices,
                     std::vector<double>& squared_distances) const {
  const size_t kk = std::min<size_t>(static_cast<size_t>(k), static_cast<size_t>(P_.rows()));
  std::vector<Eigen::Index> idx(kk);
  squared_distances.resize(kk);
  const size_t found =
      tree_->kd.index->knnSearch(p.data(), kk, idx.data(), squared_distances.data());
  indices.resize(found);
  squared_distances.resize(found);
  for (size_t i = 0; i < found; ++i) indices[i] = static_cast<int>(idx[i]);
}

namespace {

const TriMesh& checked(const TriMesh& mesh) {
  SCULPTOR_CHECK(mesh.V.rows() > 0 && mesh.F.rows() > 0, InvalidArgument,
                 "surface index: the mesh is empty ({} vertices, {} triangles)", mesh.V.rows(),
                 mesh.F.rows());
  SCULPTOR_CHECK(mesh.V.allFinite(), InvalidArgument,
                 "surface index: non-finite vertex coordinates");
  SCULPTOR_CHECK(mesh.F.minCoeff() >= 0 && mesh.F.maxCoeff() < mesh.V.rows(), InvalidArgument,
                 "surface index: triangle indices outside 0..{}", mesh.V.rows() - 1);
  return mesh;
}

}  // namespace

SurfaceIndex::SurfaceIndex(const TriMesh& mesh)
    : V_(checked(mesh).V),
      F_(mesh.F),
      N_(per_vertex_normals(V_, F_)),
      boundary_(boundary_vertex_mask(F_, static_cast<int>(V_.rows()))),
      bvh_(V_, F_) {}
SurfaceIndex::~SurfaceIndex() = default;

const std::vector<std::pair<int, int>>& SurfaceIndex::boundary_edges() const {
  std::call_once(boundary_edges_once_, [this] {
    std::vector<std::pair<int, int>> e;
    e.reserve(static_cast<size_t>(3 * F_.rows()));
    for (int f = 0; f < F_.rows(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int a = F_(f, k), b = F_(f, (k + 1) % 3);
        e.emplace_back(std::min(a, b), std::max(a, b));
      }
    std::sort(e.begin(), e.end());
    for (size_t i = 0; i < e.size();) {
      size_t j = i;
      while (j < e.size() && e[j] == e[i]) ++j;
      if (j - i == 1) boundary_edges_.push_back(e[i]);
      i = j;
    }
  });
  return boundary_edges_;
}

int SurfaceIndex::nearest_vertex(const Eigen::Vector3d& p, double* squared_distance) const {
  std::call_once(vertex_index_once_, [this] { vertex_index_ = std::make_unique<PointIndex>(V_); });
  return vertex_index_->nearest(p, squared_distance);
}

SurfacePoint SurfaceIndex::closest_point(const Eigen::Vector3d& p) const {
  const TriangleBvh::Closest c = bvh_.closest_point(p);
  SurfacePoint best;
  if (c.face < 0) {  // p not finite
    best.distance = c.distance;
    return best;
  }
  best.point = c.point;
  best.face = c.face;
  best.bary = c.bary;
  best.distance = c.distance;
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  int inside = 0;
  bool all_boundary = true;
  for (int k = 0; k < 3; ++k) {
    const int v = F_(c.face, k);
    n += c.bary(k) * N_.row(v).transpose();
    if (c.bary(k) > 1e-9) {
      ++inside;
      all_boundary = all_boundary && boundary_[static_cast<size_t>(v)];
    }
  }
  const double len = n.norm();
  best.normal = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
  best.on_boundary = inside < 3 && all_boundary;
  return best;
}

}  // namespace sculptor
