// Jaw separation: bone pieces, seeded depth watershed, loose pieces (jaw_separation.hpp; the seeds
// are jaw_seeds.cpp).
#include "sculptor/volume/jaw_separation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <utility>

#include "sculptor/anatomy/ct_synthesis.hpp"
#include "sculptor/core/error.hpp"
#include "volume/label_bytes.hpp"
#include "volume/masks.hpp"

namespace sculptor::volume {
using detail::Grid;
using detail::kMand;
using detail::kMax;
using detail::kRemoved;
constexpr std::uint8_t kSpine = kSpineSeedLabel;

BonePieces bone_pieces(const BoneMask& bone, const SegmentOptions& o) {
  const Grid g{bone.mask.dims};
  BonePieces b;
  std::vector<std::size_t> sizes;
  b.num_components = detail::label_components(g, bone.mask.voxels, 1, b.component, sizes);
  const double voxel_ml = bone.mask.spacing_mm.prod() / 1000.0;
  const std::size_t min_voxels = static_cast<std::size_t>(o.min_component_ml / voxel_ml);
  b.core.dims = bone.mask.dims;
  b.core.spacing_mm = bone.mask.spacing_mm;
  b.core.origin_mm = bone.mask.origin_mm;
  b.core.direction = bone.mask.direction;
  b.core.voxels.assign(g.n(), 0);
  for (std::size_t p = 0; p < g.n(); ++p)
    b.core.voxels[p] = b.component[p] && sizes[b.component[p]] >= std::max<std::size_t>(min_voxels, 1);
  b.depth = anatomy::inside_depth_mm(b.core, o.num_threads());
  return b;
}

VolumeU8 seeded_watershed(const BonePieces& pieces, const JawSeeds& seeds, bool separate_jaws) {
  const Grid g{pieces.core.dims};
  const std::vector<std::uint8_t>& core = pieces.core.voxels;
  const std::vector<float>& depth = pieces.depth.voxels;
  VolumeU8 labels;
  labels.dims = pieces.core.dims;
  labels.spacing_mm = pieces.core.spacing_mm;
  labels.origin_mm = pieces.core.origin_mm;
  labels.direction = pieces.core.direction;
  labels.voxels.assign(g.n(), 0);
  std::vector<std::uint8_t>& lab = labels.voxels;
  constexpr double kBin = 0.05;  // mm per bucket
  float dmax = 0;
  for (std::size_t p = 0; p < g.n(); ++p)
    if (core[p]) dmax = std::max(dmax, depth[p]);
  const int nbins = static_cast<int>(dmax / kBin) + 2;
  std::vector<std::deque<std::uint32_t>> bucket(static_cast<std::size_t>(nbins));  // FIFO: fronts at one level advance together
  auto bin_of = [&](std::size_t p) { return std::clamp(static_cast<int>(depth[p] / kBin), 0, nbins - 1); };
  auto seed = [&](const std::vector<std::size_t>& s, std::uint8_t l) {
    for (std::size_t p : s)
      if (!lab[p]) {
        lab[p] = l;
        bucket[bin_of(p)].push_back(static_cast<std::uint32_t>(p));
      }
  };
  if (separate_jaws) {
    seed(seeds.spine, kSpine);
    if (seeds.chin_in_view || seeds.from_landmarks) seed(seeds.mandible, kMand);
  }
  seed(seeds.maxilla, kMax);
  if (!separate_jaws) {
    for (std::size_t p = 0; p < g.n(); ++p)
      if (core[p]) lab[p] = kMax;
    return labels;
  }
  const std::ptrdiff_t sx = 1, sy = g.dims.x(), sz = static_cast<std::ptrdiff_t>(g.dims.x()) * g.dims.y();
  int top = nbins - 1;
  while (top >= 0) {
    if (bucket[top].empty()) {
      --top;
      continue;
    }
    const std::size_t p = bucket[top].front();
    bucket[top].pop_front();
    const Eigen::Vector3i c = g.ijk(p);
    const std::array<std::pair<bool, std::ptrdiff_t>, 6> nb{{{c.x() > 0, -sx}, {c.x() + 1 < g.dims.x(), sx},
                                                             {c.y() > 0, -sy}, {c.y() + 1 < g.dims.y(), sy},
                                                             {c.z() > 0, -sz}, {c.z() + 1 < g.dims.z(), sz}}};
    for (const auto& [ok, d] : nb) {
      if (!ok) continue;
      const std::size_t q = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(p) + d);
      if (!core[q] || lab[q]) continue;
      lab[q] = lab[p];
      const int b = std::min(bin_of(q), top);  // never above the current level
      bucket[b].push_back(static_cast<std::uint32_t>(q));
    }
  }
  return labels;
}

std::size_t attach_loose_pieces(VolumeU8& labels, const BonePieces& pieces, const OcclusalPlane& occlusal,
                                const SegmentOptions& o) {
  const Grid g{labels.dims};
  std::vector<std::uint8_t>& lab = labels.voxels;
  const std::vector<std::uint8_t>& core = pieces.core.voxels;
  const std::vector<int>& comp = pieces.component;
  const int ncomp = pieces.num_components;
  const int steps = static_cast<int>(std::ceil(o.attach_mm / labels.spacing_mm.minCoeff()));
  std::vector<std::uint8_t> reach = lab;
  for (std::uint8_t& r : reach)
    if (r == kSpine) r = 0;
  std::vector<std::size_t> front;
  for (std::size_t p = 0; p < g.n(); ++p)
    if (reach[p]) front.push_back(p);
  detail::grow_by_steps(g, std::move(front), steps, [&](std::size_t p, std::size_t q) {
    if (reach[q] || (core[q] && lab[q])) return false;
    reach[q] = reach[p];
    return true;
  });
  std::vector<std::array<std::size_t, 8>> votes(static_cast<std::size_t>(ncomp) + 1);
  for (auto& v : votes) v.fill(0);
  std::vector<double> side(static_cast<std::size_t>(ncomp) + 1, 0.0);  // summed height over the plane
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (!comp[p] || lab[p]) continue;
    if (reach[p]) ++votes[comp[p]][reach[p]];
    if (occlusal.found) {
      const Eigen::Vector3d x = detail::voxel_world(labels, g, p);
      side[comp[p]] += x.y() - occlusal.y(x);
    }
  }
  // A loose crown touching the other jaw's crowns in occlusion is reached by that jaw first
  // (seed 102: three upper crowns, 1.1 ml, went to the mandible; our crowns have no roots, so
  // a crown is loose when its crest gap exceeds a voxel): a piece within reach of a jaw goes to
  // the jaw on its side of the occlusal plane.
  if (occlusal.found && o.separate_jaws)
    for (int c = 1; c <= ncomp; ++c) {
      auto& v = votes[static_cast<std::size_t>(c)];
      if (v[kMand] + v[kMax] == 0) continue;
      const bool above = side[static_cast<std::size_t>(c)] > 0;
      v[above ? kMax : kMand] += v[kMand] + v[kMax] + 1;
    }
  std::size_t removed = 0;
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (!comp[p]) continue;
    if (lab[p] == kSpine) {
      lab[p] = kRemoved;
      ++removed;
      continue;
    }
    if (lab[p]) continue;
    const auto& v = votes[comp[p]];
    lab[p] = v[kMand] > v[kMax] ? kMand : v[kMax] > 0 ? kMax : kRemoved;
    removed += lab[p] == kRemoved;
  }
  return removed;
}

JawLabels separate_jaws(const BoneMask& bone, const IntensityLevels& levels, const SegmentOptions& o) {
  const BonePieces pieces = bone_pieces(bone, o);
  SCULPTOR_CHECK(std::any_of(pieces.core.voxels.begin(), pieces.core.voxels.end(), [](std::uint8_t c) { return c != 0; }),
                 NumericalError, "segment_ct: no bone piece reaches {:.2f} ml (only fragments above {:.0f} HU)",
                 o.min_component_ml, levels.bone_iso_hu);
  JawSeeds seeds = jaw_seeds(bone, pieces, levels, o);
  JawLabels out;
  out.labels = seeded_watershed(pieces, seeds, o.separate_jaws);
  const double voxel_ml = bone.mask.spacing_mm.prod() / 1000.0;
  out.removed_ml = static_cast<double>(attach_loose_pieces(out.labels, pieces, seeds.occlusal, o)) * voxel_ml;
  std::size_t n_mand = 0, n_max = 0;
  for (std::uint8_t l : out.labels.voxels) n_mand += l == kMand, n_max += l == kMax;
  out.mandible_ml = static_cast<double>(n_mand) * voxel_ml;
  out.maxilla_ml = static_cast<double>(n_max) * voxel_ml;
  out.occlusal = seeds.occlusal;
  out.seeds = std::move(seeds.description);
  out.warnings = std::move(seeds.warnings);
  if (o.separate_jaws && seeds.chin_in_view && out.mandible_ml < 15.0)
    out.warnings.push_back(fmt::format("mandible only {:.1f} ml (an adult mandible is 40-80 ml): cropped volume, edentulous or not in the field of view?", out.mandible_ml));
  return out;
}

}  // namespace sculptor::volume
