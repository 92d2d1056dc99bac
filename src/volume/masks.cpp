// Mask operations (masks.hpp).
#include "volume/masks.hpp"

#include <omp.h>

#include <algorithm>
#include <numeric>
#include <utility>

namespace sculptor::volume::detail {

// 6-connected labelling of voxels with mask[p] == value; labels start at 1 (0 = not in mask).
// Returns the number of components and fills sizes (index = label). Works on runs along i
// (union-find of runs that overlap in the neighbouring row and slice), which is several times
// faster than a voxel flood on head-sized volumes.
int label_components(const Grid& g, const std::vector<std::uint8_t>& mask, std::uint8_t value,
                     std::vector<int>& labels, std::vector<std::size_t>& sizes,
                     std::vector<bool>* touches_border) {
  const int nx = g.dims.x(), ny = g.dims.y(), nz = g.dims.z();
  struct Run {
    int i0, i1;  // [i0, i1)
  };
  std::vector<Run> runs;
  std::vector<std::size_t> row_start(static_cast<std::size_t>(ny) * nz + 1, 0);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      const std::size_t row = static_cast<std::size_t>(k) * ny + j;
      row_start[row] = runs.size();
      const std::uint8_t* m = mask.data() + g.idx(0, j, k);
      int i = 0;
      while (i < nx) {
        while (i < nx && m[i] != value) ++i;
        if (i == nx) break;
        const int i0 = i;
        while (i < nx && m[i] == value) ++i;
        runs.push_back({i0, i});
      }
    }
  row_start.back() = runs.size();
  std::vector<std::uint32_t> parent(runs.size());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  auto unite_rows = [&](std::size_t ra, std::size_t rb) {  // runs of two neighbouring rows
    std::size_t a = row_start[ra], b = row_start[rb];
    const std::size_t ae = row_start[ra + 1], be = row_start[rb + 1];
    while (a < ae && b < be) {
      if (runs[a].i0 < runs[b].i1 && runs[b].i0 < runs[a].i1) {
        const std::uint32_t x = find(static_cast<std::uint32_t>(a)), y = find(static_cast<std::uint32_t>(b));
        if (x != y) parent[std::max(x, y)] = std::min(x, y);
      }
      if (runs[a].i1 < runs[b].i1) ++a;
      else ++b;
    }
  };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      const std::size_t row = static_cast<std::size_t>(k) * ny + j;
      if (j > 0) unite_rows(row, row - 1);
      if (k > 0) unite_rows(row, row - ny);
    }
  std::vector<int> comp_of(runs.size(), 0);
  int count = 0;
  sizes.assign(1, 0);
  if (touches_border) touches_border->assign(1, false);
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const std::uint32_t root = find(static_cast<std::uint32_t>(r));
    if (root == r) {
      comp_of[r] = ++count;
      sizes.push_back(0);
      if (touches_border) touches_border->push_back(false);
    } else {
      comp_of[r] = comp_of[root];  // roots are the smallest index of their set: seen first
    }
  }
  labels.assign(g.n(), 0);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      const std::size_t row = static_cast<std::size_t>(k) * ny + j;
      const bool edge_row = j == 0 || k == 0 || j == ny - 1 || k == nz - 1;
      for (std::size_t r = row_start[row]; r < row_start[row + 1]; ++r) {
        const int c = comp_of[r];
        sizes[c] += static_cast<std::size_t>(runs[r].i1 - runs[r].i0);
        if (touches_border && (edge_row || runs[r].i0 == 0 || runs[r].i1 == nx)) (*touches_border)[c] = true;
        int* l = labels.data() + g.idx(0, j, k);
        std::fill(l + runs[r].i0, l + runs[r].i1, c);
      }
    }
  return count;
}

// Per-slice (2D) hole filling across the voxel axis `axis`.
void fill_holes_2d(const Grid& g, std::vector<std::uint8_t>& mask, int axis, int threads) {
  const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
  const int n1 = g.dims(a1), n2 = g.dims(a2);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 4)
  for (int s = 0; s < g.dims(axis); ++s) {
    std::vector<std::uint8_t> seen(static_cast<std::size_t>(n1) * n2, 0);
    auto at = [&](int u, int v) {
      Eigen::Vector3i c;
      c(axis) = s;
      c(a1) = u;
      c(a2) = v;
      return g.idx(c.x(), c.y(), c.z());
    };
    std::vector<std::pair<int, int>> stack;
    auto push = [&](int u, int v) {
      const std::size_t l = static_cast<std::size_t>(v) * n1 + u;
      if (!seen[l] && !mask[at(u, v)]) {
        seen[l] = 1;
        stack.emplace_back(u, v);
      }
    };
    for (int u = 0; u < n1; ++u) push(u, 0), push(u, n2 - 1);
    for (int v = 0; v < n2; ++v) push(0, v), push(n1 - 1, v);
    while (!stack.empty()) {
      const auto [u, v] = stack.back();
      stack.pop_back();
      if (u > 0) push(u - 1, v);
      if (u + 1 < n1) push(u + 1, v);
      if (v > 0) push(u, v - 1);
      if (v + 1 < n2) push(u, v + 1);
    }
    for (int v = 0; v < n2; ++v)
      for (int u = 0; u < n1; ++u)
        if (!seen[static_cast<std::size_t>(v) * n1 + u]) mask[at(u, v)] = 1;
  }
}

// Box dilation / erosion by r voxels along each axis (separable running max/min).
void morph(const Grid& g, std::vector<std::uint8_t>& m, int r, bool dilate) {
  if (r <= 0) return;
  std::vector<std::uint8_t> line;
  for (int axis = 0; axis < 3; ++axis) {
    const int n = g.dims(axis), a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    const std::size_t stride = axis == 0 ? 1 : axis == 1 ? g.dims.x() : static_cast<std::size_t>(g.dims.x()) * g.dims.y();
    line.resize(static_cast<std::size_t>(n));
    for (int p2 = 0; p2 < g.dims(a2); ++p2)
      for (int p1 = 0; p1 < g.dims(a1); ++p1) {
        Eigen::Vector3i c = Eigen::Vector3i::Zero();
        c(a1) = p1;
        c(a2) = p2;
        std::uint8_t* base = m.data() + g.idx(c.x(), c.y(), c.z());
        for (int q = 0; q < n; ++q) line[q] = base[q * stride];
        for (int q = 0; q < n; ++q) {
          std::uint8_t v = line[q];
          for (int t = std::max(0, q - r); t <= std::min(n - 1, q + r); ++t)
            v = dilate ? std::max(v, line[t]) : std::min(v, line[t]);
          base[q * stride] = v;
        }
      }
  }
}
Blocks block_sums(const VolumeI16& ct, double coarse_mm, double threshold) {
  Blocks b;
  for (int a = 0; a < 3; ++a) {
    b.factor(a) = std::max(1, static_cast<int>(std::lround(coarse_mm / ct.spacing_mm(a))));
    b.g.dims(a) = (ct.dims(a) + b.factor(a) - 1) / b.factor(a);
  }
  b.sum.assign(b.g.n(), 0.0f);
  b.count.assign(b.g.n(), 0.0f);
  b.above.assign(b.g.n(), 0.0f);
  for (int k = 0; k < ct.dims.z(); ++k)
    for (int j = 0; j < ct.dims.y(); ++j) {
      const std::size_t row = b.g.idx(0, j / b.factor.y(), k / b.factor.z());
      for (int i = 0; i < ct.dims.x(); ++i) {
        const std::size_t q = row + static_cast<std::size_t>(i / b.factor.x());
        const std::int16_t v = ct.at(i, j, k);
        b.sum[q] += v;
        b.count[q] += 1.0f;
        b.above[q] += v >= threshold ? 1.0f : 0.0f;
      }
    }
  return b;
}

void keep_largest_component(const Grid& g, std::vector<std::uint8_t>& mask) {
  std::vector<int> labels;
  std::vector<std::size_t> sizes;
  if (label_components(g, mask, 1, labels, sizes) == 0) return;
  const int largest = static_cast<int>(std::max_element(sizes.begin() + 1, sizes.end()) - sizes.begin());
  for (std::size_t q = 0; q < g.n(); ++q) mask[q] = labels[q] == largest;
}

std::vector<std::uint8_t> head_region(const VolumeI16& ct, double skin_iso, double coarse_mm, double open_mm,
                                      double keep_ml, double* removed_ml) {
  const Blocks b = block_sums(ct, coarse_mm, skin_iso);
  const Grid& g = b.g;
  const Eigen::Vector3i& f = b.factor;
  const double block_ml = ct.spacing_mm.prod() * f.prod() / 1000.0;
  std::vector<std::uint8_t> tissue(g.n());
  for (std::size_t q = 0; q < g.n(); ++q) tissue[q] = b.mean_at_least(q, skin_iso);
  const int r = std::max(1, static_cast<int>(std::lround(open_mm / (ct.spacing_mm.cwiseProduct(f.cast<double>())).maxCoeff())));
  std::vector<std::uint8_t> core = tissue;
  morph(g, core, r, false);
  morph(g, core, r, true);
  for (std::size_t q = 0; q < g.n(); ++q) core[q] = core[q] && tissue[q];
  std::vector<std::uint8_t> head = core;
  keep_largest_component(g, head);
  std::vector<int> labels;
  std::vector<std::size_t> sizes;
  // Pieces the opening cut off: small ones touching the head are the head's (ears).
  std::vector<std::uint8_t> rest(g.n());
  for (std::size_t q = 0; q < g.n(); ++q) rest[q] = tissue[q] && !head[q];
  const int nr = label_components(g, rest, 1, labels, sizes);
  std::vector<std::uint8_t> touching(static_cast<std::size_t>(nr) + 1, 0);
  std::vector<std::uint8_t> grown = head;
  morph(g, grown, 1, true);
  for (std::size_t q = 0; q < g.n(); ++q)
    if (labels[q] && grown[q]) touching[labels[q]] = 1;
  double removed = 0;
  for (std::size_t q = 0; q < g.n(); ++q) {
    if (!labels[q]) continue;
    if (touching[labels[q]] && static_cast<double>(sizes[labels[q]]) * block_ml < keep_ml) head[q] = 1;
    else removed += block_ml;
  }
  fill_holes(g, head, [](int, const std::vector<int>&) { return true; });
  morph(g, head, 1, true);
  if (removed_ml) *removed_ml = removed;
  std::vector<std::uint8_t> out(ct.num_voxels());
  for (int k = 0; k < ct.dims.z(); ++k)
    for (int j = 0; j < ct.dims.y(); ++j) {
      const std::size_t row = g.idx(0, j / f.y(), k / f.z());
      std::uint8_t* o = out.data() + ct.index(0, j, k);
      for (int i = 0; i < ct.dims.x(); ++i) o[i] = head[row + static_cast<std::size_t>(i / f.x())];
    }
  return out;
}

}  // namespace sculptor::volume::detail
