// The bone's mask on a crop around it, marrow filling, and per-label bone surfaces (bone.hpp).
#include "sculptor/volume/bone.hpp"

#include <algorithm>

#include "sculptor/core/error.hpp"
#include "sculptor/volume/surface.hpp"
#include "volume/masks.hpp"

namespace sculptor::volume {
using detail::Grid;
using detail::label_components;
using detail::morph;

BoneMask bone_mask(const VolumeI16& ct, const VolumeU8& head, const IntensityLevels& levels) {
  const Grid full{ct.dims};
  Eigen::Vector3i lo = ct.dims, hi = Eigen::Vector3i::Constant(-1);
  for (int k = 0; k < ct.dims.z(); ++k)
    for (int j = 0; j < ct.dims.y(); ++j)
      for (int i = 0; i < ct.dims.x(); ++i)
        if (ct.voxels[full.idx(i, j, k)] >= levels.bone_threshold_hu && head.voxels[full.idx(i, j, k)]) {
          lo = lo.cwiseMin(Eigen::Vector3i(i, j, k));
          hi = hi.cwiseMax(Eigen::Vector3i(i, j, k));
        }
  SCULPTOR_CHECK(hi.x() >= 0, NumericalError, "segment_ct: no voxel reaches the bone threshold {:.0f} HU: no bone in the volume",
                 levels.bone_threshold_hu);
  const Eigen::Vector3i pad = Eigen::Vector3i::Constant(4);
  lo = (lo - pad).cwiseMax(Eigen::Vector3i::Zero());
  hi = (hi + pad).cwiseMin(ct.dims - Eigen::Vector3i::Ones());
  BoneMask b;
  b.first_voxel = lo;
  b.ct_dims = ct.dims;
  b.hu.dims = hi - lo + Eigen::Vector3i::Ones();
  b.hu.spacing_mm = ct.spacing_mm;
  b.hu.direction = ct.direction;
  b.hu.origin_mm = ct.world(lo.x(), lo.y(), lo.z());
  const Grid g{b.hu.dims};
  std::vector<std::size_t> to_full(g.n());
  for (std::size_t p = 0; p < g.n(); ++p) {
    const Eigen::Vector3i c = g.ijk(p) + lo;
    to_full[p] = full.idx(c.x(), c.y(), c.z());
  }
  b.hu.voxels.resize(g.n());
  for (std::size_t p = 0; p < g.n(); ++p) b.hu.voxels[p] = ct.voxels[to_full[p]];
  const std::vector<std::int16_t>& hu = b.hu.voxels;
  b.mask.dims = b.hu.dims;
  b.mask.spacing_mm = b.hu.spacing_mm;
  b.mask.direction = b.hu.direction;
  b.mask.origin_mm = b.hu.origin_mm;
  std::vector<std::uint8_t>& mask = b.mask.voxels;
  mask.resize(g.n());
  for (std::size_t p = 0; p < g.n(); ++p) mask[p] = hu[p] >= levels.bone_iso_hu && head.voxels[to_full[p]];
  std::vector<int> comp;
  std::vector<std::size_t> sizes;
  const int n = label_components(g, mask, 1, comp, sizes);
  std::vector<bool> strong(static_cast<std::size_t>(n) + 1, false);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (comp[p] && hu[p] >= levels.bone_threshold_hu) strong[comp[p]] = true;
  for (std::size_t p = 0; p < g.n(); ++p) mask[p] = comp[p] && strong[comp[p]];
  return b;
}

void fill_marrow(BoneMask& b, const IntensityLevels& levels) {
  const Grid g{b.mask.dims};
  std::vector<std::uint8_t>& mask = b.mask.voxels;
  const std::vector<std::int16_t>& hu = b.hu.voxels;
  std::vector<std::uint8_t> closed = mask;
  morph(g, closed, 1, true);
  morph(g, closed, 1, false);
  const double marrow_min = levels.soft_peak_hu + 0.25 * (levels.bone_iso_hu - levels.soft_peak_hu);
  std::vector<std::uint8_t> before = closed;
  detail::fill_holes(g, closed, [&](int, const std::vector<int>&) { return true; });
  // Candidates: the filled holes, and the voxels the closing added deep inside the closed mask
  // (leaving the thin cancellous layers the closing itself shut out of the mask left closed
  // inner surfaces 1.5 mm under the cortex: they are not holes of `closed`).
  std::vector<std::uint8_t> deep = closed;
  morph(g, deep, 1, false);
  std::vector<std::uint8_t> hole(g.n());
  for (std::size_t p = 0; p < g.n(); ++p) hole[p] = !mask[p] && ((closed[p] && !before[p]) || deep[p]);
  std::vector<int> hl;
  std::vector<std::size_t> hs;
  const int nh = label_components(g, hole, 1, hl, hs);
  std::vector<double> mean(static_cast<std::size_t>(nh) + 1, 0.0);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (hl[p]) mean[hl[p]] += hu[p];
  for (int c = 1; c <= nh; ++c) mean[c] /= static_cast<double>(hs[c]);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (hl[p] && mean[hl[p]] >= marrow_min) mask[p] = 1;
}

TriMesh bone_surface(const BoneMask& bone, const VolumeU8& labels, CtLabel label, const IntensityLevels& levels,
                     const SegmentOptions& o) {
  const Grid g{bone.mask.dims};
  const std::vector<std::uint8_t>& lab = labels.voxels;
  const std::vector<std::uint8_t>& mask = bone.mask.voxels;
  const std::vector<std::int16_t>& hu = bone.hu.voxels;
  const std::uint8_t which = static_cast<std::uint8_t>(label);
  Eigen::Vector3i a = g.dims, b = Eigen::Vector3i::Constant(-1);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (lab[p] == which) {
      const Eigen::Vector3i c = g.ijk(p);
      a = a.cwiseMin(c);
      b = b.cwiseMax(c);
    }
  if (b.x() < 0) return {};
  a -= Eigen::Vector3i::Constant(3);
  b += Eigen::Vector3i::Constant(3);
  VolumeF f;
  f.dims = b - a + Eigen::Vector3i::Ones();
  f.spacing_mm = bone.hu.spacing_mm;
  f.direction = bone.hu.direction;
  f.origin_mm = bone.hu.world(a.x(), a.y(), a.z());
  const float low = static_cast<float>(levels.soft_peak_hu), high = static_cast<float>(levels.cortical_peak_hu);
  f.voxels.assign(f.num_voxels(), low);
  std::vector<std::uint8_t> near(g.n(), 0);  // within 2 voxels of the label
  for (std::size_t p = 0; p < g.n(); ++p) near[p] = lab[p] == which;
  morph(g, near, 2, true);
  for (int k = 0; k < f.dims.z(); ++k)
    for (int j = 0; j < f.dims.y(); ++j)
      for (int i = 0; i < f.dims.x(); ++i) {
        const Eigen::Vector3i c(a.x() + i, a.y() + j, a.z() + k);
        if ((c.array() < 0).any() || (c.array() >= g.dims.array()).any()) continue;
        if (i == 0 || j == 0 || k == 0 || i + 1 == f.dims.x() || j + 1 == f.dims.y() || k + 1 == f.dims.z()) continue;
        const std::size_t p = g.idx(c.x(), c.y(), c.z());
        float v = low;
        if (lab[p] == which) v = hu[p] >= levels.bone_iso_hu ? hu[p] : high;
        else if (near[p] && !mask[p]) v = std::min<float>(hu[p], static_cast<float>(levels.bone_iso_hu) - 1.0f);
        f.voxels[f.index(i, j, k)] = v;
      }
  SurfaceOptions so;
  so.iso = levels.bone_iso_hu;
  so.smoothing_iterations = o.smoothing_iterations;
  so.smoothing_passband = o.smoothing_passband;
  so.target_vertices = o.bone_target_vertices;
  so.min_component_area_mm2 = 10.0;
  return extract_surface(f, so);
}

}  // namespace sculptor::volume
