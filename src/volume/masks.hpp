#pragma once
// Mask operations of the CT pipeline on plain uint8 / int32 arrays over a voxel box: labelling,
// hole filling, box morphology, breadth-first growth. Written here rather than with ITK filters:
// each is a few lines of textbook flood fill, and ITK's filter templates would cost minutes of
// compile time per translation unit on 2 cores, and they run on a crop around the bone.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "sculptor/core/volume.hpp"

namespace sculptor::volume::detail {

// A box of voxels [lo, hi) of a grid, and index helpers.
struct Grid {
  Eigen::Vector3i dims;
  std::size_t n() const { return static_cast<std::size_t>(dims.x()) * dims.y() * dims.z(); }
  std::size_t idx(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * dims.y() + j) * dims.x() + i;
  }
  Eigen::Vector3i ijk(std::size_t p) const {
    const int i = static_cast<int>(p % dims.x());
    const std::size_t q = p / dims.x();
    return {i, static_cast<int>(q % dims.y()), static_cast<int>(q / dims.y())};
  }
};

// World position (model frame, mm) of voxel p of a volume on grid g (g.dims == v.dims).
template <class T>
Eigen::Vector3d voxel_world(const Volume<T>& v, const Grid& g, std::size_t p) {
  const Eigen::Vector3i c = g.ijk(p);
  return v.world(c.x(), c.y(), c.z());
}

// Breadth-first growth over the 6 face neighbours for `steps` voxel steps from `front`:
// `join(p, q)` says whether neighbour q of front voxel p joins the next front (and marks it).
// Returns every voxel that joined.
template <class Join>
std::vector<std::size_t> grow_by_steps(const Grid& g, std::vector<std::size_t> front, int steps, Join&& join) {
  std::vector<std::size_t> joined;
  for (int s = 0; s < steps && !front.empty(); ++s) {
    std::vector<std::size_t> next;
    for (std::size_t p : front) {
      const Eigen::Vector3i c = g.ijk(p);
      for (int a = 0; a < 3; ++a)
        for (int dlt : {-1, 1}) {
          Eigen::Vector3i e = c;
          e(a) += dlt;
          if (e(a) < 0 || e(a) >= g.dims(a)) continue;
          const std::size_t q = g.idx(e.x(), e.y(), e.z());
          if (join(p, q)) next.push_back(q);
        }
    }
    joined.insert(joined.end(), next.begin(), next.end());
    front.swap(next);
  }
  return joined;
}

// 6-connected labelling of voxels with mask[p] == value; labels start at 1 (0 = not in mask).
// Returns the number of components and fills sizes (index = label). Works on runs along i
// (union-find of runs that overlap in the neighbouring row and slice), which is several times
// faster than a voxel flood on head-sized volumes.
int label_components(const Grid& g, const std::vector<std::uint8_t>& mask, std::uint8_t value,
                     std::vector<int>& labels, std::vector<std::size_t>& sizes,
                     std::vector<bool>* touches_border = nullptr);

// Per-slice (2D) hole filling across the voxel axis `axis`.
void fill_holes_2d(const Grid& g, std::vector<std::uint8_t>& mask, int axis, int threads);

// Box dilation / erosion by r voxels along each axis (separable running max/min).
void morph(const Grid& g, std::vector<std::uint8_t>& m, int r, bool dilate);

// Sets mask to 1 in the enclosed holes (0-components not touching the border) that `accept`.
template <class Accept>
void fill_holes(const Grid& g, std::vector<std::uint8_t>& mask, Accept accept) {
  std::vector<int> labels;
  std::vector<std::size_t> sizes;
  std::vector<bool> border;
  const int n = label_components(g, mask, 0, labels, sizes, &border);
  std::vector<bool> fill(static_cast<std::size_t>(n) + 1, false);
  for (int c = 1; c <= n; ++c) fill[c] = !border[c] && accept(c, labels);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (labels[p] && fill[labels[p]]) mask[p] = 1;
}


// Sums of a CT over blocks of about coarse_mm per side (an integer number of voxels per axis),
// with the voxel count of each block and how many of its voxels are >= `threshold`.
struct Blocks {
  Grid g;
  Eigen::Vector3i factor;  // voxels per block along i, j, k
  std::vector<float> sum, count, above;
  bool mean_at_least(std::size_t q, double level) const { return sum[q] >= level * count[q]; }
};
Blocks block_sums(const VolumeI16& ct, double coarse_mm, double threshold);

// Keeps the largest 6-connected piece of a 0/1 mask (nothing when the mask is empty).
void keep_largest_component(const Grid& g, std::vector<std::uint8_t>& mask);

// The head without what lies against it (head rests, tables, immobilisation masks, cables):
// tissue (block means >= skin_iso on a grid of about coarse_mm) opened by a box of
// 2 * open_mm + 1 voxels, its largest piece, and the pieces the opening cut off that are small
// (< keep_ml: ears, the nose tip) and touch it. Returns a mask on the full grid (1 = head, holes
// filled) dilated by one coarse voxel, so that the partial-volume boundary stays inside it;
// `removed_ml` is the tissue left out.
std::vector<std::uint8_t> head_region(const VolumeI16& ct, double skin_iso, double coarse_mm, double open_mm,
                                      double keep_ml, double* removed_ml);

}  // namespace sculptor::volume::detail
