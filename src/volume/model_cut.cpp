// The model-guided cuts of the jaw labels: re-split, cranium, other bone (model_cut.hpp).
#include "sculptor/volume/model_cut.hpp"

#include <Eigen/Geometry>
#include <algorithm>

#include "volume/label_bytes.hpp"
#include "volume/masks.hpp"

namespace sculptor::volume {
using detail::Grid;
using detail::kCranium;
using detail::kMand;
using detail::kMax;
using detail::kRemoved;

namespace {

// The fitted head's vertices of the model's mandible.
Eigen::MatrixX3d fitted_mandible(const SculptorModel& model, const SkullFit& skull) {
  const ModelPart& mp = model.parts[static_cast<std::size_t>(model.find_part("mandible"))];
  return skull.head.middleRows(mp.first_vertex, mp.num_vertices);
}
}  // namespace

JawResplit resplit_jaws_by_model(VolumeU8& labels, const SculptorModel& model, const SkullFit& skull,
                                 const ModelGuideOptions& o, int threads) {
  const Grid g{labels.dims};
  std::vector<std::uint8_t>& lab = labels.voxels;
  const double cap = o.resplit_within_mm + o.resplit_closer_mm + 2.0;
  // A move needs the other jaw within reach, so both grids are needed only in the fitted
  // mandible's box (+ the cap): beyond it no voxel is near the mandible, and a mandible voxel
  // there is other bone (remove_other_bone_by_model). Outside a grid the distance reads +cap, a
  // true lower bound. (Clipping the mandible's grid to the box both jaws share, as before, left
  // the rami behind the maxilla unsplit: 2.0 ml in a jaws-only view.)
  const Eigen::MatrixX3d mv = fitted_mandible(model, skull);
  const Eigen::AlignedBox3d mandible_box(Eigen::Vector3d(mv.colwise().minCoeff().transpose().array() - cap),
                                         Eigen::Vector3d(mv.colwise().maxCoeff().transpose().array() + cap));
  const PartDistance d_mand(model, skull, "mandible", cap, 1.5, false);
  const PartDistance d_max(model, skull, "maxilla", cap, 1.5, false, mandible_box);
  std::size_t to_max = 0, to_mand = 0;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 4096) reduction(+ : to_max, to_mand)
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (lab[p] != kMand && lab[p] != kMax) continue;
    const Eigen::Vector3d x = detail::voxel_world(labels, g, p);
    const double own = lab[p] == kMand ? d_mand(x) : d_max(x), other = lab[p] == kMand ? d_max(x) : d_mand(x);
    if (other <= o.resplit_within_mm && own - other >= o.resplit_closer_mm) {
      (lab[p] == kMand ? to_max : to_mand) += 1;
      lab[p] = lab[p] == kMand ? kMax : kMand;
    }
  }
  return {to_max, to_mand};
}

std::size_t cut_cranium_by_model(VolumeU8& labels, const SculptorModel& model, const SkullFit& skull,
                                 const ModelGuideOptions& o, int threads) {
  const Grid g{labels.dims};
  std::vector<std::uint8_t>& lab = labels.voxels;
  const double margin = o.maxilla_margin_mm;
  const PartDistance region(model, skull, "maxilla", margin + 2.0, 2.0);
  std::size_t n_cran = 0;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 4096) reduction(+ : n_cran)
  for (std::size_t p = 0; p < g.n(); ++p)
    if (lab[p] == kMax && region(detail::voxel_world(labels, g, p)) > margin) {
      lab[p] = kCranium;
      ++n_cran;
    }
  return n_cran;
}

OtherBone remove_other_bone_by_model(VolumeU8& labels, const SculptorModel& model, const SkullFit& skull,
                                     const ModelGuideOptions& o) {
  const Grid g{labels.dims};
  std::vector<std::uint8_t>& lab = labels.voxels;
  auto world = [&](std::size_t p) { return detail::voxel_world(labels, g, p); };
  const double margin = o.maxilla_margin_mm;
  const double top = fitted_mandible(model, skull).col(1).maxCoeff();
  const PartDistance d_mand(model, skull, "mandible", margin + 2.0, 2.0);
  std::vector<int> pieces;
  std::vector<std::size_t> piece_sizes;
  // Mandible pieces: the nearest voxel of each to the fitted mandible.
  const int nm = detail::label_components(g, lab, kMand, pieces, piece_sizes);
  std::vector<double> piece_near(static_cast<std::size_t>(nm) + 1, 1e300);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (pieces[p] > 0) {
      double& near = piece_near[static_cast<std::size_t>(pieces[p])];
      if (near > margin) near = std::min(near, d_mand(world(p)));
    }
  OtherBone out;
  for (std::size_t p = 0; p < g.n(); ++p)
    if (pieces[p] > 0 && piece_near[static_cast<std::size_t>(pieces[p])] > margin) {
      lab[p] = kRemoved;
      ++out.from_mandible;
    }
  const int np = detail::label_components(g, lab, kCranium, pieces, piece_sizes);
  std::vector<double> piece_top(static_cast<std::size_t>(np) + 1, -1e300);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (pieces[p] > 0) piece_top[static_cast<std::size_t>(pieces[p])] = std::max(piece_top[static_cast<std::size_t>(pieces[p])], world(p).y());
  for (std::size_t p = 0; p < g.n(); ++p)
    if (pieces[p] > 0 && piece_top[static_cast<std::size_t>(pieces[p])] < top - 5.0) {
      lab[p] = kRemoved;
      ++out.from_cranium;
    }
  return out;
}

}  // namespace sculptor::volume
