// Seeds of the jaw separation: from landmarks, and the automatic markers (jaw_separation.hpp).
#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "sculptor/volume/jaw_separation.hpp"
#include "volume/masks.hpp"

namespace sculptor::volume {
using detail::Grid;

JawSeeds landmark_jaw_seeds(const VolumeU8& core_vol, const io::LandmarkSet& landmarks) {
  static const std::vector<std::string> mand_names = {"menton", "pogonion", "gnathion", "B_point", "infradentale", "Me", "Pog", "Gn", "B", "gonion_left", "gonion_right", "condylion_left", "condylion_right", "coronoid_tip_left", "coronoid_tip_right", "sigmoid_notch_left", "sigmoid_notch_right"};
  static const std::vector<std::string> max_names = {"ANS", "PNS", "A_point", "A", "prosthion", "orbitale_left", "orbitale_right", "nasion", "zygion_left", "zygion_right", "zygomatic_buttress_left", "zygomatic_buttress_right", "infraorbital_foramen_left", "infraorbital_foramen_right"};
  const Grid g{core_vol.dims};
  const std::vector<std::uint8_t>& core = core_vol.voxels;
  JawSeeds s;
  for (std::size_t l = 0; l < landmarks.names.size(); ++l) {
    const std::string& name = landmarks.names[l];
    const bool mand = std::find(mand_names.begin(), mand_names.end(), name) != mand_names.end();
    const bool maxi = std::find(max_names.begin(), max_names.end(), name) != max_names.end();
    if (!mand && !maxi) continue;
    const Eigen::Vector3d x = landmarks.points.row(static_cast<Eigen::Index>(l)).transpose();
    const Eigen::Vector3d c = core_vol.voxel_coords(x);
    // Core voxels within 3 mm of the landmark.
    const Eigen::Vector3i r = (Eigen::Vector3d::Constant(3.0).cwiseQuotient(core_vol.spacing_mm)).array().ceil().cast<int>();
    for (int k = std::max(0, int(c.z()) - r.z()); k <= std::min(g.dims.z() - 1, int(c.z()) + r.z()); ++k)
      for (int j = std::max(0, int(c.y()) - r.y()); j <= std::min(g.dims.y() - 1, int(c.y()) + r.y()); ++j)
        for (int i = std::max(0, int(c.x()) - r.x()); i <= std::min(g.dims.x() - 1, int(c.x()) + r.x()); ++i) {
          const std::size_t p = g.idx(i, j, k);
          if (core[p] && (detail::voxel_world(core_vol, g, p) - x).norm() <= 3.0) (mand ? s.mandible : s.maxilla).push_back(p);
        }
  }
  s.from_landmarks = !s.mandible.empty() && !s.maxilla.empty();
  if (s.from_landmarks) s.description = fmt::format("landmarks: {} mandible and {} maxilla seed voxels", s.mandible.size(), s.maxilla.size());
  else s.warnings.push_back("landmarks given but none lies within 3 mm of bone for both jaws");
  return s;
}

void add_automatic_jaw_seeds(JawSeeds& s, const BoneMask& bone, const BonePieces& pieces, const IntensityLevels& levels) {
  const VolumeI16& crop = bone.hu;
  const Grid g{crop.dims};
  const std::vector<std::uint8_t>& core = pieces.core.voxels;
  const std::vector<std::int16_t>& hu = crop.voxels;
  auto world = [&](std::size_t p) { return detail::voxel_world(crop, g, p); };
  std::vector<std::size_t>&seeds_mand = s.mandible, &seeds_max = s.maxilla, &seeds_spine = s.spine;
  OcclusalPlane& plane = s.occlusal;
  Eigen::AlignedBox3d box;
  for (std::size_t p = 0; p < g.n(); ++p)
    if (core[p]) box.extend(world(p));
  // The chin is the lowest anterior bone and the top of the bone is maxilla (or cranium). The
  // occlusal plane y = a + b z + c x is fitted to the enamel (the densest tissue, > cortex + 600
  // HU) in the anterior lower half; bone well below it (4 mm) is mandible and enamel just above it
  // is upper crowns, enamel just below lower crowns, so teeth go to their jaw even where crowns
  // touch; midline bone 15 mm above it is maxilla (palate, nose, cranium). The spine, when
  // present, is the lowest posterior midline bone and reaches the chin's level.
  const Eigen::Vector3d mid = box.center();
  double chin_y = 1e300, top_y = -1e300, spine_y = 1e300, spine_z = 0;
  Eigen::Vector3d chin = Eigen::Vector3d::Zero();
  // The chin: the bone farthest forward and down (1.5 z - y), which is the chin rather than
  // the upper incisors (35 mm higher, a few mm ahead in most bites) or the cervical spine (75 mm
  // behind it, however far down the neck the scan goes within ~100 mm). In a class II bite the
  // incisors can win (LUCY seed 104: 8-15 mm ahead of the chin, 18 mm higher): when that point has
  // enamel within 3 mm (denser than cortex + 600 HU: a tooth, not a chin), the lowest bone within 20 mm
  // behind it (and 15 mm of its x) replaces it if it lies more than 10 mm lower.
  Eigen::Vector3d lowest = Eigen::Vector3d::Constant(1e300);
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (!core[p]) continue;
    const Eigen::Vector3d x = world(p);
    top_y = std::max(top_y, x.y());
    if (1.5 * x.z() - x.y() > 1.5 * chin.z() - chin_y || chin_y > 1e299) chin_y = x.y(), chin = x;
    if (x.z() < mid.z() && std::abs(x.x() - mid.x()) < 15.0 && x.y() < spine_y) spine_y = x.y(), spine_z = x.z();
  }
  bool chin_is_tooth = false;
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (!core[p]) continue;
    const Eigen::Vector3d x = world(p);
    if (x.z() > chin.z() - 20.0 && std::abs(x.x() - chin.x()) < 15.0 && x.y() < lowest.y()) lowest = x;
    chin_is_tooth = chin_is_tooth || (hu[p] >= levels.cortical_peak_hu + 600.0 && (x - chin).squaredNorm() < 9.0);
  }
  if (chin_is_tooth && lowest.y() < chin_y - 10.0) chin_y = lowest.y(), chin = lowest;
  // ... and lies well behind the chin (C1-C3 are 60-80 mm behind it): a jaw's own posterior
  // midline bone within 25 mm of the chin's height was taken for a spine (LUCY seed 104: the
  // spine seed flooded both jaws, 1.0 ml of mandible left).
  const bool spine = spine_y < chin_y + 25.0 && spine_z < chin.z() - 40.0;
  auto in_spine_zone = [&](const Eigen::Vector3d& x) {
    return spine && x.z() < mid.z() && std::abs(x.x() - mid.x()) < 15.0;
  };
  // The chin must be in the field of view: anterior bone running out of the bottom of the grid
  // is a scan that starts above the mandibular body (a cranium-only or skull-base scan); its
  // lowest anterior bone is no chin, and no mandible is made up from it.
  int s_axis = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(crop.direction(1, a)) > std::abs(crop.direction(1, s_axis))) s_axis = a;
  const int bottom_index = crop.direction(1, s_axis) > 0 ? 0 : bone.ct_dims(s_axis) - 1;
  auto at_bottom = [&](std::size_t p) { return std::abs(g.ijk(p)(s_axis) + bone.first_voxel(s_axis) - bottom_index) <= 1; };
  double cut_front_mm2 = 0;
  const double slice_mm2 = crop.spacing_mm.prod() / crop.spacing_mm(s_axis);
  for (std::size_t p = 0; p < g.n(); ++p)
    if (core[p] && at_bottom(p) && world(p).z() > chin.z() - 30.0) cut_front_mm2 += slice_mm2;
  s.chin_in_view = cut_front_mm2 < 20.0;
  if (!s.chin_in_view)
    s.warnings.push_back(fmt::format(
        "no mandible in the field of view: {:.0f} mm^2 of anterior bone run out of the bottom of the grid, so the "
        "chin is not in view (at most parts of the rami); all bone labelled maxilla / cranium", cut_front_mm2));
  // Adult bounds of the mandible from its chin (menton): condylion at most ~95 mm above it and
  // ~110 mm behind it (Co-Gn 120-130 mm in adult men); bone beyond these with a 20 mm margin
  // is cranium, and bone below the chin well behind it is the cervical spine or the hyoid.
  // Seeding them whole keeps the jaw's flood out of the skull base and the spine where the
  // joints are fused at thick slices (CThead: 2 mm slices).
  auto beyond_mandible = [&](const Eigen::Vector3d& x) { return x.y() > chin_y + 110.0 || x.z() < chin.z() - 112.0; };
  auto below_and_behind = [&](const Eigen::Vector3d& x) { return x.y() < chin_y - 3.0 && x.z() < chin.z() - 35.0; };
  const double enamel = levels.cortical_peak_hu + 600.0;
  // y = a + b z + c x: the plane may roll (an asymmetric mandible cants it); a plane without
  // the x term sat 1-2 mm off the crowns of one side and left them unseeded (seed 102: three
  // upper crowns flooded from the mandible).
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  std::size_t n_enamel = 0;
  double enamel_front_z = -1e300;
  const double half_y = chin_y + 0.5 * (top_y - chin_y);
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (!core[p] || hu[p] < enamel) continue;
    const Eigen::Vector3d x = world(p);
    if (x.y() > half_y || x.z() < mid.z() - 10.0 || in_spine_zone(x) || hu[p] >= 3000) continue;
    enamel_front_z = std::max(enamel_front_z, x.z());
    const Eigen::Vector3d r(1.0, x.z(), x.x() - mid.x());
    ata += r * r.transpose();
    atb += r * x.y();
    ++n_enamel;
  }
  bool occlusal = n_enamel >= 200 && std::abs(ata.determinant()) > 1e-9;
  plane.mid = mid;
  if (occlusal) {
    plane.coeffs = ata.ldlt().solve(atb);
    const Eigen::Vector3d& c = plane.coeffs;
    occlusal = c.allFinite() && std::abs(c(1)) < 1.0 && std::abs(c(2)) < 0.5 &&
               c(0) + c(1) * chin.z() + c(2) * (chin.x() - mid.x()) > chin_y + 5.0;
  }
  plane.found = occlusal;
  const std::size_t before_mand = seeds_mand.size(), before_max = seeds_max.size();
  std::vector<std::size_t> crown_mand, crown_max;
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (!core[p]) continue;
    const Eigen::Vector3d x = world(p);
    if (x.y() > top_y - 3.0 || beyond_mandible(x)) seeds_max.push_back(p);
    if (below_and_behind(x) || (at_bottom(p) && x.z() < chin.z() - 35.0)) seeds_spine.push_back(p);
    // Midline bone well behind the chin is no mandible (a U whose symphysis is ~15 mm deep and
    // whose arms are > 20 mm off the midline from the molars back): below the bite it is the
    // spine or the hyoid, above it the palate and the skull base.
    if (std::abs(x.x() - mid.x()) < 20.0 && x.z() < chin.z() - 50.0)
      (x.y() < (occlusal ? plane.y(x) : chin_y + 35.0) ? seeds_spine : seeds_max).push_back(p);
    if ((x - chin).norm() < 8.0) seeds_mand.push_back(p);
    if (in_spine_zone(x) && x.y() < spine_y + 3.0) seeds_spine.push_back(p);
    // The occlusal plane's seeds hold in the dental region only (the arch reaches ~50 mm behind
    // the chin; a tilted plane extended to the back of the head put the occiput "below the
    // bite": CThead's occipital bone went to the mandible).
    const bool dental = x.z() > chin.z() - 70.0 && !beyond_mandible(x) &&
                        !(std::abs(x.x() - mid.x()) < 20.0 && x.z() < chin.z() - 50.0);
    if (occlusal && dental && !in_spine_zone(x)) {
      const double dy = x.y() - plane.y(x);
      if (dy < -4.0 && x.y() > chin_y - 1.0) seeds_mand.push_back(p);
      // Incisors and canines (the front 14 mm of the arch) only from 4 mm off the plane: with
      // an overbite the upper incisal edges lie below the plane and the lower ones above it
      // (seeding them from 1 mm gave upper incisor tips to the mandible); the watershed
      // splits the edges at the overjet.
      const bool front_teeth = x.z() > enamel_front_z - 14.0;
      const double near_mm = front_teeth ? 4.0 : 1.0, far_mm = front_teeth ? 12.0 : 9.0;
      if (hu[p] >= enamel && dy < -near_mm && dy > -far_mm) crown_mand.push_back(p);
      if (hu[p] >= enamel && dy > near_mm && dy < far_mm) crown_max.push_back(p);
      // Midline bone well above the teeth: palate, nasal skeleton, cranium (the rami are lateral).
      if (dy > 15.0 && std::abs(x.x() - chin.x()) < 25.0) seeds_max.push_back(p);
    }
  }
  // Enamel seeds lie on the crowns' thin shell, so in the depth watershed they flood late, and
  // where two crowns meet in a broad contact the other jaw's front entered the crown's deep
  // dentine first (seed 102: 1.1 ml of upper crowns to the mandible). Each crown seed grows
  // through its crown (bone on the same side of the plane and as far off it as the seeds, for
  // 4 mm of in-plane voxel steps) so that the marker sits in the crown's basin.
  if (occlusal) {
    const double front_z = enamel_front_z - 14.0;
    auto grow = [&](const std::vector<std::size_t>& crown, double sign, std::vector<std::size_t>& out) {
      std::vector<std::uint8_t> seen(g.n(), 0);
      for (std::size_t p : crown) seen[p] = 1;
      out.insert(out.end(), crown.begin(), crown.end());
      const int hops = static_cast<int>(std::ceil(4.0 / crop.spacing_mm.minCoeff()));
      const std::vector<std::size_t> grown = detail::grow_by_steps(g, crown, hops, [&](std::size_t, std::size_t q) {
        if (seen[q] || !core[q]) return false;
        seen[q] = 1;
        const Eigen::Vector3d x = world(q);
        return sign * (x.y() - plane.y(x)) >= (x.z() > front_z ? 4.0 : 1.0);
      });
      out.insert(out.end(), grown.begin(), grown.end());
    };
    grow(crown_mand, -1.0, seeds_mand);
    grow(crown_max, 1.0, seeds_max);
  }
  const Eigen::Vector3d& c = plane.coeffs;
  if (!occlusal) s.warnings.push_back(fmt::format("no occlusal plane found ({} enamel voxels above {:.0f} HU, plane {:.1f} {:.3f}): jaws separated from the chin and top seeds only", n_enamel, enamel, c(0), c(1)));
  s.description += fmt::format("{}automatic: chin (lowest anterior bone) at ({:.1f}, {:.1f}, {:.1f}) mm, top of bone at y {:.1f} mm{}{}; {} mandible and {} maxilla marker voxels",
                               s.description.empty() ? "" : "; ", chin.x(), chin_y, chin.z(), top_y,
                               occlusal ? fmt::format(", occlusal plane y = {:.1f} + {:.3f} z + {:.3f} x mm from {} enamel voxels", c(0), c(1), c(2), n_enamel) : "",
                               spine ? fmt::format(", spine (lowest posterior midline bone) at y {:.1f}, z {:.1f} mm", spine_y, spine_z) : "",
                               seeds_mand.size() - before_mand, seeds_max.size() - before_max);
}

JawSeeds jaw_seeds(const BoneMask& bone, const BonePieces& pieces, const IntensityLevels& levels, const SegmentOptions& o) {
  if (!o.separate_jaws) {
    JawSeeds s;
    s.description = "jaws not separated (all bone labelled maxilla)";
    return s;
  }
  JawSeeds s = o.landmarks ? landmark_jaw_seeds(pieces.core, *o.landmarks) : JawSeeds{};
  add_automatic_jaw_seeds(s, bone, pieces, levels);
  return s;
}

}  // namespace sculptor::volume
