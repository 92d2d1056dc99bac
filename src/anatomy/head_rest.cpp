// A head rest and the table under it for a CT scene (ct_synthesis.hpp).
#include <Eigen/Geometry>
#include <limits>

#include "anatomy/geometry.hpp"
#include "sculptor/anatomy/ct_synthesis.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/primitives.hpp"

namespace sculptor::anatomy {

void HeadRestOptions::validate() const {
  SCULPTOR_CHECK(
      radius_mm > 0 && thickness_mm > 0 && length_mm > 0 && table_thickness_mm > 0 &&
          table_half_width_mm > 0,
      InvalidArgument,
      "HeadRestOptions: radius_mm {}, thickness_mm {}, length_mm {}, table_thickness_mm {}, "
      "table_half_width_mm {} must be positive",
      radius_mm, thickness_mm, length_mm, table_thickness_mm, table_half_width_mm);
  SCULPTOR_CHECK(half_angle_deg > 0 && half_angle_deg < 90, InvalidArgument,
                 "HeadRestOptions.half_angle_deg {} must be in (0, 90)", half_angle_deg);
  SCULPTOR_CHECK(
      contact_mm >= 0 && table_gap_mm >= 0 && table_overhang_mm >= 0, InvalidArgument,
      "HeadRestOptions: contact_mm {}, table_gap_mm {}, table_overhang_mm {} must be >= 0",
      contact_mm, table_gap_mm, table_overhang_mm);
}

HeadRest head_rest(const std::vector<CtStructure>& scene, const HeadRestOptions& o) {
  o.validate();
  std::vector<Eigen::Vector3d> soft;
  Eigen::AlignedBox3d box;
  for (const CtStructure& s : scene)
    for (Eigen::Index v = 0; v < s.mesh.V.rows(); ++v) {
      box.extend(s.mesh.V.row(v).transpose());
      if (s.label == TissueLabel::SoftTissue) soft.push_back(s.mesh.V.row(v).transpose());
    }
  SCULPTOR_CHECK(!soft.empty(), InvalidArgument,
                 "head_rest: the scene has no soft tissue to lie on the rest");
  Eigen::AlignedBox3d soft_box;
  for (const Eigen::Vector3d& p : soft) soft_box.extend(p);
  const double cx = soft_box.center().x();
  // The rest is centred along +Y on the most posterior soft tissue near the midline.
  Eigen::Vector3d back = soft.front();
  for (const Eigen::Vector3d& p : soft)
    if (std::abs(p.x() - cx) < 10.0 && (p.z() < back.z() || std::abs(back.x() - cx) >= 10.0))
      back = p;
  const double y0 = back.y() - 0.5 * o.length_mm, y1 = back.y() + 0.5 * o.length_mm;
  const double half = detail::rad(o.half_angle_deg);
  // How far the soft tissue reaches beyond the inner radius for the arc's axis at z = za (grows
  // with za); the axis is put where that is contact_mm, by bisection.
  auto reach = [&](double za) {
    double d = -std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& p : soft) {
      if (p.y() < y0 || p.y() > y1 || p.z() >= za) continue;
      if (std::atan2(std::abs(p.x() - cx), za - p.z()) > half) continue;
      d = std::max(d, std::hypot(p.x() - cx, p.z() - za) - o.radius_mm);
    }
    return d;
  };
  double lo = back.z() + o.radius_mm - 100.0, hi = back.z() + o.radius_mm + o.contact_mm;
  SCULPTOR_CHECK(reach(lo) < o.contact_mm, InvalidArgument,
                 "head_rest: the soft tissue is too wide for a rest of radius {} mm", o.radius_mm);
  for (int it = 0; it < 50; ++it) {
    const double mid = 0.5 * (lo + hi);
    (reach(mid) < o.contact_mm ? lo : hi) = mid;
  }
  const double za = lo;
  std::vector<Eigen::Vector3d> path;
  std::vector<Eigen::Vector2d> scale;
  const double r = o.radius_mm + 0.5 * o.thickness_mm;
  for (int k = 0; k <= 32; ++k) {
    const double t = -half + 2 * half * k / 32;
    path.emplace_back(cx + r * std::sin(t), back.y(), za - r * std::cos(t));
    scale.emplace_back(0.5 * o.length_mm, 0.5 * o.thickness_mm);
  }
  HeadRest out;
  out.rest =
      detail::swept_tube(path, detail::superellipse(48, 8.0), scale, Eigen::Vector3d::UnitY());
  // The table: symmetric about the scene's centre along +Y and X so that a grid centred on the
  // scene stays where it was without it.
  box.extend(Eigen::Vector3d(cx, y0, za - r));
  box.extend(Eigen::Vector3d(cx, y1, za - r));
  const double z_top = za - o.radius_mm - o.thickness_mm - o.table_gap_mm;
  const double half_y = 0.5 * box.sizes().y() + o.table_overhang_mm;
  out.table = box_mesh(
      {cx - o.table_half_width_mm, box.center().y() - half_y, z_top - o.table_thickness_mm},
      {cx + o.table_half_width_mm, box.center().y() + half_y, z_top});
  return out;
}

}  // namespace sculptor::anatomy
