#include "sculptor/registration/surface_index.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <limits>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor::registration {

namespace {
using KdTree = nanoflann::KDTreeEigenMatrixAdaptor<Eigen::MatrixX3d, 3>;
}

struct PointIndex::Tree {
  explicit Tree(const Eigen::MatrixX3d& P) : kd(3, std::cref(P), 16) {}
  KdTree kd;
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
  const size_t found = tree_->kd.index->knnSearch(p.data(), kk, idx.data(), squared_distances.data());
  indices.resize(found);
  squared_distances.resize(found);
  for (size_t i = 0; i < found; ++i) indices[i] = static_cast<int>(idx[i]);
}

struct SurfaceIndex::Tree {
  explicit Tree(const Eigen::MatrixX3d& V) : kd(3, std::cref(V), 16) {}
  KdTree kd;
};

SurfaceIndex::SurfaceIndex(const TriMesh& mesh, int candidates)
    : V_(mesh.V), F_(mesh.F), candidates_(candidates) {
  SCULPTOR_CHECK(V_.rows() > 0 && F_.rows() > 0, InvalidArgument,
                 "surface index: the mesh is empty ({} vertices, {} triangles)", V_.rows(),
                 F_.rows());
  SCULPTOR_CHECK(V_.allFinite(), InvalidArgument, "surface index: non-finite vertex coordinates");
  SCULPTOR_CHECK(F_.minCoeff() >= 0 && F_.maxCoeff() < V_.rows(), InvalidArgument,
                 "surface index: triangle indices outside 0..{}", V_.rows() - 1);
  SCULPTOR_CHECK(candidates >= 1, InvalidArgument, "surface index: candidates must be >= 1");
  N_ = per_vertex_normals(V_, F_);
  boundary_ = boundary_vertex_mask(F_, static_cast<int>(V_.rows()));
  vf_offset_.assign(static_cast<size_t>(V_.rows()) + 1, 0);
  for (int f = 0; f < F_.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++vf_offset_[static_cast<size_t>(F_(f, k)) + 1];
  for (size_t i = 1; i < vf_offset_.size(); ++i) vf_offset_[i] += vf_offset_[i - 1];
  vf_faces_.resize(static_cast<size_t>(vf_offset_.back()));
  std::vector<int> fill(vf_offset_.begin(), vf_offset_.end() - 1);
  for (int f = 0; f < F_.rows(); ++f)
    for (int k = 0; k < 3; ++k) vf_faces_[static_cast<size_t>(fill[static_cast<size_t>(F_(f, k))]++)] = f;
  tree_ = std::make_unique<Tree>(V_);
}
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
  Eigen::Index idx = 0;
  double d2 = 0;
  tree_->kd.index->knnSearch(p.data(), 1, &idx, &d2);
  if (squared_distance) *squared_distance = d2;
  return static_cast<int>(idx);
}

SurfacePoint SurfaceIndex::closest_point(const Eigen::Vector3d& p) const {
  constexpr int kMax = 32;
  const int k = std::min<int>({candidates_, kMax, static_cast<int>(V_.rows())});
  Eigen::Index idx[kMax];
  double d2[kMax];
  const size_t found = tree_->kd.index->knnSearch(p.data(), static_cast<size_t>(k), idx, d2);
  SurfacePoint best;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (size_t c = 0; c < found; ++c) {
    const auto v = static_cast<size_t>(idx[c]);
    for (int o = vf_offset_[v]; o < vf_offset_[v + 1]; ++o) {
      const int f = vf_faces_[static_cast<size_t>(o)];
      Eigen::Vector3d bary;
      const Eigen::Vector3d q =
          closest_point_on_triangle(p, V_.row(F_(f, 0)).transpose(), V_.row(F_(f, 1)).transpose(),
                                    V_.row(F_(f, 2)).transpose(), bary);
      const double dd = (q - p).squaredNorm();
      if (dd < best_d2) {
        best_d2 = dd;
        best.point = q;
        best.face = f;
        best.bary = bary;
      }
    }
  }
  if (best.face < 0) {  // isolated vertices only: fall back to the nearest vertex
    best.point = V_.row(idx[0]).transpose();
    best.normal = N_.row(idx[0]).transpose();
    best.distance = std::sqrt(d2[0]);
    best.on_boundary = true;
    return best;
  }
  best.distance = std::sqrt(best_d2);
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  int inside = 0;
  bool all_boundary = true;
  for (int k2 = 0; k2 < 3; ++k2) {
    const int v = F_(best.face, k2);
    n += best.bary(k2) * N_.row(v).transpose();
    if (best.bary(k2) > 1e-9) {
      ++inside;
      all_boundary = all_boundary && boundary_[static_cast<size_t>(v)];
    }
  }
  const double len = n.norm();
  best.normal = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
  best.on_boundary = inside < 3 && all_boundary;
  return best;
}

}  // namespace sculptor::registration
