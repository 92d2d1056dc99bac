// segment_ct's steps called one by one (intensity_levels.hpp, skin.hpp, bone.hpp,
// jaw_separation.hpp): what each promises, and that composed by hand they are segment_ct.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/volume/bone.hpp"
#include "sculptor/volume/intensity_levels.hpp"
#include "sculptor/volume/jaw_separation.hpp"
#include "sculptor/volume/segment.hpp"
#include "sculptor/volume/skin.hpp"
#include "sculptor/volume/validate.hpp"
#include "volume/coarse_lucy.hpp"

namespace {

using namespace sculptor;

const test::CoarseLucy& lucy() {
  static const test::CoarseLucy c = test::make_coarse_lucy(21);
  return c;
}

std::size_t count(const std::vector<std::uint8_t>& v, std::uint8_t value) {
  return static_cast<std::size_t>(std::count(v.begin(), v.end(), value));
}

TEST(SegmentSteps, HistogramPeaksOfAKnownMixture) {
  // Air, soft tissue and bone in 5 : 4 : 1, each spread over +-10 HU.
  std::vector<std::int16_t> hu;
  for (int r = 0; r < 200; ++r)
    for (int t = -10; t <= 10; ++t) {
      for (int n = 0; n < 5; ++n) hu.push_back(static_cast<std::int16_t>(-1000 + t));
      for (int n = 0; n < 4; ++n) hu.push_back(static_cast<std::int16_t>(40 + t));
      hu.push_back(static_cast<std::int16_t>(1200 + t));
    }
  const volume::HistogramPeaks p = volume::histogram_peaks(hu);
  EXPECT_NEAR(p.air_hu, -1000, 1);
  EXPECT_NEAR(p.soft_tissue_hu, 40, 1);
  EXPECT_NEAR(p.cortical_hu, 1200, 1);
  EXPECT_TRUE(p.warnings.empty());
  // Otsu of the part above soft tissue + 150 HU: only bone lies there, so it splits the bone.
  EXPECT_GE(p.otsu_hu, 1190);
  EXPECT_LE(p.otsu_hu, 1211);
  // No air, nothing above soft tissue.
  const volume::HistogramPeaks soft = volume::histogram_peaks(std::vector<std::int16_t>(1000, 40));
  EXPECT_EQ(soft.air_hu, -1000.0);
  EXPECT_EQ(soft.warnings.size(), 1u);
  EXPECT_TRUE(std::isnan(soft.otsu_hu) && std::isnan(soft.cortical_hu));
  // The levels: halfway between the peaks; options' values win.
  volume::SegmentOptions o;
  const volume::IntensityLevels l = volume::intensity_levels(p, nullptr, o);
  EXPECT_DOUBLE_EQ(l.skin_iso_hu, 0.5 * (p.air_hu + p.soft_tissue_hu));
  EXPECT_DOUBLE_EQ(l.bone_iso_hu, 0.5 * (p.soft_tissue_hu + p.cortical_hu));
  EXPECT_DOUBLE_EQ(l.bone_threshold_hu, std::max(p.otsu_hu, l.bone_iso_hu));
  o.bone_iso_hu = 300;
  EXPECT_DOUBLE_EQ(volume::intensity_levels(p, nullptr, o).bone_iso_hu, 300);
}

TEST(SegmentSteps, ComposedByHandTheyAreSegmentCt) {
  const VolumeI16& ct = lucy().hu;
  const volume::SegmentOptions o;
  const volume::Segmentation seg = volume::segment_ct(ct, o);

  const volume::PreparedCt c = volume::prepare_ct(ct, o);
  EXPECT_EQ(c.levels.bone_iso_hu, seg.report.bone_iso_hu);
  EXPECT_EQ(c.levels.skin_iso_hu, seg.report.skin_iso_hu);
  EXPECT_LT(c.levels.air_peak_hu, c.levels.skin_iso_hu);
  EXPECT_LT(c.levels.skin_iso_hu, c.levels.soft_peak_hu);
  EXPECT_LT(c.levels.soft_peak_hu, c.levels.bone_iso_hu);
  EXPECT_LE(c.levels.bone_iso_hu, c.levels.bone_threshold_hu);

  const volume::HeadRegion head = volume::head_region(c.hu, c.levels, o);
  ASSERT_EQ(head.mask.voxels.size(), c.hu.num_voxels());
  volume::BoneMask bone = volume::bone_mask(c.hu, head.mask, c.levels);
  // The crop holds every voxel at the bone threshold inside the head, and the mask lies inside
  // the head and at or above the bone iso.
  ASSERT_EQ(bone.mask.voxels.size(), bone.hu.num_voxels());
  std::size_t below_iso = 0;
  for (std::size_t p = 0; p < bone.mask.voxels.size(); ++p) below_iso += bone.mask.voxels[p] && bone.hu.voxels[p] < c.levels.bone_iso_hu;
  EXPECT_EQ(below_iso, 0u);
  const std::size_t before = count(bone.mask.voxels, 1);
  const std::vector<std::uint8_t> hysteresis = bone.mask.voxels;
  volume::fill_marrow(bone, c.levels);
  const std::size_t after = count(bone.mask.voxels, 1);
  EXPECT_GT(after, before);  // LUCY's bones have a cancellous core below the bone iso
  std::size_t lost = 0;  // marrow only adds
  for (std::size_t p = 0; p < hysteresis.size(); ++p) lost += hysteresis[p] && !bone.mask.voxels[p];
  EXPECT_EQ(lost, 0u);

  const volume::BonePieces pieces = volume::bone_pieces(bone, o);
  const volume::JawSeeds seeds = volume::jaw_seeds(bone, pieces, c.levels, o);
  EXPECT_TRUE(seeds.occlusal.found);
  EXPECT_TRUE(seeds.chin_in_view);
  EXPECT_FALSE(seeds.mandible.empty());
  EXPECT_FALSE(seeds.maxilla.empty());
  EXPECT_TRUE(std::all_of(seeds.mandible.begin(), seeds.mandible.end(), [&](std::size_t p) { return pieces.core.voxels[p] == 1; }));
  const volume::JawLabels jaws = volume::separate_jaws(bone, c.levels, o);
  EXPECT_EQ(jaws.seeds, seeds.description);
  EXPECT_EQ(jaws.mandible_ml, seg.report.mandible_ml);
  EXPECT_EQ(jaws.maxilla_ml, seg.report.maxilla_ml);
  EXPECT_EQ(jaws.removed_ml, seg.report.removed_ml);
  const double voxel_ml = c.hu.spacing_mm.prod() / 1000.0;
  EXPECT_DOUBLE_EQ(jaws.mandible_ml, static_cast<double>(count(jaws.labels.voxels, 3)) * voxel_ml);
  // The labels are segment_ct's on the crop.
  std::size_t differ = 0;
  for (int k = 0; k < jaws.labels.dims.z(); ++k)
    for (int j = 0; j < jaws.labels.dims.y(); ++j)
      for (int i = 0; i < jaws.labels.dims.x(); ++i) {
        const std::uint8_t l = jaws.labels.at(i, j, k);
        differ += l && seg.labels.at(i + bone.first_voxel.x(), j + bone.first_voxel.y(), k + bone.first_voxel.z()) != l;
      }
  EXPECT_EQ(differ, 0u);

  const TriMesh mandible = volume::bone_surface(bone, jaws.labels, volume::CtLabel::Mandible, c.levels, o);
  EXPECT_EQ(mandible.V, seg.mandible.V);
  EXPECT_EQ(mandible.F, seg.mandible.F);
  EXPECT_EQ(volume::non_manifold_or_boundary_edges(mandible), 0);
  EXPECT_EQ(volume::bone_surface(bone, jaws.labels, volume::CtLabel::Cranium, c.levels, o).num_vertices(), 0);

  const volume::SkinMask skin = volume::skin_mask(c.hu, head.mask, c.levels, o);
  EXPECT_EQ(skin.head_ml, seg.report.head_ml);
  const volume::FaceSurface face = volume::face_surface(c.hu, skin, c.levels, mandible, {}, o);
  EXPECT_EQ(face.face.V, seg.face.V);
  // Cropped in front of the condyles: no face vertex behind the mandible's back.
  EXPECT_GE(face.face.V.col(2).minCoeff(), mandible.V.col(2).minCoeff());
  EXPECT_GT(volume::skin_surface(c.hu, skin, c.levels, o).num_vertices(), face.face.num_vertices());
}

TEST(SegmentSteps, BoneMaskWithoutBoneThrows) {
  const VolumeI16& ct = lucy().hu;
  const volume::PreparedCt c = volume::prepare_ct(ct, {});
  volume::IntensityLevels l = c.levels;
  l.bone_threshold_hu = 40000;  // above every int16 value
  const volume::HeadRegion head = volume::head_region(c.hu, c.levels, {});
  EXPECT_THROW(volume::bone_mask(c.hu, head.mask, l), NumericalError);
}

}  // namespace
