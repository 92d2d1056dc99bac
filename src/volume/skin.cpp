// Head region, skin mask and face surface of the CT segmentation (skin.hpp).
#include "sculptor/volume/skin.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/volume/surface.hpp"
#include "volume/masks.hpp"

namespace sculptor::volume {
using detail::Grid;

namespace {
VolumeU8 mask_like(const VolumeI16& ct) {
  VolumeU8 m;
  m.dims = ct.dims;
  m.spacing_mm = ct.spacing_mm;
  m.origin_mm = ct.origin_mm;
  m.direction = ct.direction;
  return m;
}
}  // namespace

HeadRegion head_region(const VolumeI16& ct, const IntensityLevels& levels, const SegmentOptions& o) {
  HeadRegion h;
  h.mask = mask_like(ct);
  h.mask.voxels = o.remove_objects ? detail::head_region(ct, levels.skin_iso_hu, 2.0, 4.0, 40.0, &h.objects_removed_ml)
                                   : std::vector<std::uint8_t>(ct.num_voxels(), 1);
  if (h.objects_removed_ml > 1.0)
    h.warnings.push_back(fmt::format("{:.0f} ml of tissue-dense material outside the head removed (head rest, table, mask?)",
                                     h.objects_removed_ml));
  return h;
}

SkinMask skin_mask(const VolumeI16& ct, const VolumeU8& head, const IntensityLevels& levels, const SegmentOptions& o) {
  const Grid full{ct.dims};
  SkinMask s;
  s.solid = mask_like(ct);
  std::vector<std::uint8_t>& skin = s.solid.voxels;
  skin.resize(full.n());
  for (std::size_t p = 0; p < full.n(); ++p) skin[p] = ct.voxels[p] >= levels.skin_iso_hu && head.voxels[p];
  detail::keep_largest_component(full, skin);
  detail::fill_holes(full, skin, [](int, const std::vector<int>&) { return true; });
  int axial = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(ct.direction(1, a)) > std::abs(ct.direction(1, axial))) axial = a;
  detail::fill_holes_2d(full, skin, axial, o.num_threads());
  std::size_t head_voxels = 0;
  for (std::uint8_t v : skin) head_voxels += v;
  s.head_ml = static_cast<double>(head_voxels) * (ct.spacing_mm.prod() / 1000.0);
  return s;
}

TriMesh skin_surface(const VolumeI16& ct, const SkinMask& skin, const IntensityLevels& levels, const SegmentOptions& o) {
  const Grid full{ct.dims};
  const std::vector<std::uint8_t>& skin_solid = skin.solid.voxels;
  // Blocks of about face_resolution_mm: a 0.48 mm grid gives millions of vertices for detail the
  // skin does not have.
  Eigen::Vector3i b = Eigen::Vector3i::Ones();
  if (o.face_resolution_mm > 0)
    for (int a = 0; a < 3; ++a) b(a) = std::max(1, static_cast<int>(std::floor(o.face_resolution_mm / ct.spacing_mm(a) + 1e-9)));
  const Eigen::Vector3i nb = (ct.dims + b - Eigen::Vector3i::Ones()).cwiseQuotient(b);
  VolumeF f;
  f.dims = nb + Eigen::Vector3i::Constant(2);  // one block of air all round: closed
  f.spacing_mm = ct.spacing_mm.cwiseProduct(b.cast<double>());
  f.direction = ct.direction;
  f.origin_mm = ct.world(0.5 * (b.x() - 1) - b.x(), 0.5 * (b.y() - 1) - b.y(), 0.5 * (b.z() - 1) - b.z());
  f.voxels.assign(f.num_voxels(), 0.0f);
  std::vector<float> count(f.num_voxels(), 0.0f);
  const float iso = static_cast<float>(levels.skin_iso_hu);
  const float soft = static_cast<float>(levels.soft_peak_hu), air = static_cast<float>(levels.air_peak_hu);
#pragma omp parallel for num_threads(o.num_threads()) schedule(static)
  for (int kb = 0; kb < nb.z(); ++kb)
    for (int k = kb * b.z(); k < std::min(ct.dims.z(), (kb + 1) * b.z()); ++k)
      for (int j = 0; j < ct.dims.y(); ++j)
        for (int i = 0; i < ct.dims.x(); ++i) {
          const std::size_t p = full.idx(i, j, k);
          const float v = ct.voxels[p];
          float x;
          if (skin_solid[p]) x = v >= iso ? v : soft;
          else x = v < iso ? v : air;
          const std::size_t q = f.index(i / b.x() + 1, j / b.y() + 1, kb + 1);
          f.voxels[q] += x;
          count[q] += 1.0f;
        }
  for (std::size_t q = 0; q < f.voxels.size(); ++q) f.voxels[q] = count[q] > 0 ? f.voxels[q] / count[q] : air;
  SurfaceOptions so;
  so.iso = levels.skin_iso_hu;
  so.smoothing_iterations = o.smoothing_iterations;
  so.smoothing_passband = o.smoothing_passband;
  so.largest_component_only = true;
  so.target_vertices = o.face_target_vertices;
  return extract_surface(f, so);
}

TriMesh crop_in_front_of_condyles(const TriMesh& skin, const TriMesh& mandible) {
  double zc = 0;
  if (mandible.num_vertices() > 0) zc = mandible.V.col(2).minCoeff();
  else zc = 0.5 * (skin.V.col(2).minCoeff() + skin.V.col(2).maxCoeff());
  std::vector<int> keep;
  for (int t = 0; t < skin.num_faces(); ++t) {
    bool in = true;
    for (int c = 0; c < 3; ++c) in = in && skin.V(skin.F(t, c), 2) >= zc;
    if (in) keep.push_back(t);
  }
  return submesh(skin, keep);
}

FaceSurface face_surface(const VolumeI16& ct, const SkinMask& skin, const IntensityLevels& levels,
                         const TriMesh& mandible, const SkullFit& skull, const SegmentOptions& o) {
  FaceSurface out;
  out.face = skin_surface(ct, skin, levels, o);
  if (!o.crop_face || out.face.num_faces() == 0) return out;
  if (skull.fitted && o.guide.cut_face) {
    SCULPTOR_CHECK(o.model != nullptr, InvalidArgument, "face_surface: a fitted skull needs SegmentOptions::model");
    try {
      out.face = crop_to_model_face(out.face, *o.model, skull);
      return out;
    } catch (const NumericalError& e) {
      out.warnings.push_back(fmt::format("model guide: the model's face could not be fitted to the skin ({}); "
                                         "the face is cut in front of the condyles instead", e.what()));
    }
  }
  out.face = crop_in_front_of_condyles(out.face, mandible);
  return out;
}

}  // namespace sculptor::volume
