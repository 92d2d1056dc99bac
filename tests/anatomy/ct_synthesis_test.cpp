#include "sculptor/anatomy/ct_synthesis.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <numeric>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/primitives.hpp"

namespace sculptor {
namespace {
using namespace sculptor::anatomy;

CtSynthesisOptions small_options() {
  CtSynthesisOptions o;
  o.spacing_mm = {0.5, 0.5, 0.5};
  o.dims = {80, 80, 0};
  o.margin_mm = 4;
  return o;
}

// Soft tissue 30 mm cube with a 16 mm bone cube inside and a tooth box on it.
std::vector<CtStructure> scene() {
  return {{box_mesh({-15, -15, -15}, {15, 15, 15}), TissueLabel::SoftTissue, TissueKind::SoftTissue},
          {box_mesh({-8, -8, -8}, {8, 8, 8}), TissueLabel::Mandible, TissueKind::Bone},
          {box_mesh({-3, 8, -3}, {3, 12, 3}), TissueLabel::Teeth, TissueKind::Tooth}};
}

// Mean and standard deviation of HU over voxels whose centres lie within `radius` mm of `p`.
std::pair<double, double> stats_near(const SyntheticCt& ct, const Eigen::Vector3d& p,
                                     double radius) {
  double s = 0, s2 = 0;
  int n = 0;
  for (int k = 0; k < ct.hu.dims.z(); ++k)
    for (int j = 0; j < ct.hu.dims.y(); ++j)
      for (int i = 0; i < ct.hu.dims.x(); ++i)
        if ((ct.hu.world(i, j, k) - p).norm() <= radius) {
          const double v = ct.hu.at(i, j, k);
          s += v, s2 += v * v, ++n;
        }
  const double mean = s / n;
  return {mean, std::sqrt(std::max(0.0, s2 / n - mean * mean))};
}

TEST(CtSynthesis, TissuesHaveTheirHounsfieldValuesAndLabels) {
  const SyntheticCt ct = synthesize_ct(scene(), small_options());
  ASSERT_EQ(ct.hu.dims.x(), 80);
  // dims.z: 30 mm of scene height + 2 x 4 mm margin, at 0.5 mm, + 1.
  EXPECT_EQ(ct.hu.dims.z(), 77);
  // Spheres of ~270 voxels: the mean of N(mu, 30 HU) noise is within 8 HU at > 4 sigma.
  const auto [air, air_sd] = stats_near(ct, {0, 0, 18}, 2.0);
  const auto [soft, soft_sd] = stats_near(ct, {0, 0, 12}, 2.0);
  const auto [marrow, marrow_sd] = stats_near(ct, {0, 0, 0}, 2.0);
  // Voxel centres 0.75 mm below the bone and tooth surfaces: inside the cortex and enamel.
  const auto [cortex, cortex_sd] = stats_near(ct, {0, -7.25, 0}, 0.45);
  const auto [enamel, enamel_sd] = stats_near(ct, {0, 11.25, 0}, 0.45);
  EXPECT_NEAR(air, -1000, 8);
  EXPECT_LT(air_sd, 30);        // air noise is cut at -1024 HU, the scanner floor
  EXPECT_NEAR(soft_sd, 30, 4);  // the configured noise
  EXPECT_NEAR(soft, 40, 8);
  EXPECT_NEAR(marrow, 450, 8);
  EXPECT_GT(cortex, 1200);
  EXPECT_GT(enamel, 2300);
  const Eigen::Vector3d c = ct.labels.voxel_coords({0, 0, 0});
  EXPECT_EQ(ct.labels.at(std::lround(c.x()), std::lround(c.y()), std::lround(c.z())),
            static_cast<std::uint8_t>(TissueLabel::Mandible));
  const Eigen::Vector3d t = ct.labels.voxel_coords({0, 10, 0});
  EXPECT_EQ(ct.labels.at(std::lround(t.x()), std::lround(t.y()), std::lround(t.z())),
            static_cast<std::uint8_t>(TissueLabel::Teeth));
}

TEST(CtSynthesis, DeterministicAcrossThreadCountsAndSeedsDiffer) {
  CtSynthesisOptions o = small_options();
  o.threads = 1;
  const SyntheticCt a = synthesize_ct(scene(), o);
  o.threads = 2;
  const SyntheticCt b = synthesize_ct(scene(), o);
  EXPECT_EQ(a.hu.voxels, b.hu.voxels);
  EXPECT_EQ(a.labels.voxels, b.labels.voxels);
  o.seed = 5;
  EXPECT_NE(synthesize_ct(scene(), o).hu.voxels, a.hu.voxels);
}

TEST(InsideDepth, MatchesBruteForceWithAnisotropicSpacing) {
  VolumeU8 mask;
  mask.dims = {9, 7, 5};
  mask.spacing_mm = {0.5, 0.7, 1.3};
  mask.voxels.assign(mask.num_voxels(), 0);
  for (int k = 1; k < 4; ++k)
    for (int j = 1; j < 6; ++j)
      for (int i = 1; i < 8; ++i) mask.at(i, j, k) = (i + j) % 5 != 0;
  const VolumeF d = inside_depth_mm(mask);
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 7; ++j)
      for (int i = 0; i < 9; ++i) {
        double best = 1e300;
        for (int kk = 0; kk < 5; ++kk)
          for (int jj = 0; jj < 7; ++jj)
            for (int ii = 0; ii < 9; ++ii)
              if (!mask.at(ii, jj, kk))
                best = std::min(
                    best,
                    mask.spacing_mm.cwiseProduct(Eigen::Vector3d(i - ii, j - jj, k - kk)).norm());
        EXPECT_NEAR(d.at(i, j, k), mask.at(i, j, k) ? best : 0.0, 1e-5)
            << i << "," << j << "," << k;
      }
}

TEST(CtSynthesis, BadOptions) {
  CtSynthesisOptions o = small_options();
  o.spacing_mm.x() = 0;
  EXPECT_THROW(synthesize_ct(scene(), o), InvalidArgument);
  EXPECT_THROW(synthesize_ct({}, small_options()), InvalidArgument);
}

TEST(CtSynthesis, MetalFillingsClipAndStreakOnlyTheirSlices) {
  CtSynthesisOptions o = small_options();
  o.noise_sigma_hu = 0;
  const SyntheticCt plain = synthesize_ct(scene(), o);
  o.metal_centres_mm = {{0, 10, 0}};
  const SyntheticCt metal = synthesize_ct(scene(), o);
  const Eigen::Vector3d c = metal.hu.voxel_coords({0, 10, 0});
  EXPECT_GE(metal.hu.at(int(std::lround(c.x())), int(std::lround(c.y())), int(std::lround(c.z()))), 2500);
  // Streaks change soft tissue in the filling's slice, nothing 5 mm above or below it.
  int changed_in = 0, changed_out = 0;
  for (int k = 0; k < metal.hu.dims.z(); ++k)
    for (int j = 0; j < metal.hu.dims.y(); ++j)
      for (int i = 0; i < metal.hu.dims.x(); ++i) {
        const int d = std::abs(metal.hu.at(i, j, k) - plain.hu.at(i, j, k));
        if (d < 20) continue;
        if (std::abs(k - c.z()) * o.spacing_mm.z() < 1.6) ++changed_in;
        if (std::abs(k - c.z()) * o.spacing_mm.z() > 5.0) ++changed_out;
      }
  EXPECT_GT(changed_in, 100);
  EXPECT_EQ(changed_out, 0);
  EXPECT_EQ(metal.labels.voxels, plain.labels.voxels);  // a filling does not change labels
}

TEST(CtSynthesis, ClosedHeadClosesTheOpenFaceOutward) {
  // An open "face": a box without its back side.
  const TriMesh box = box_mesh({-40, -50, -20}, {40, 50, 20});
  TriMesh face = box;
  std::vector<int> keep;
  for (int f = 0; f < box.num_faces(); ++f) {
    bool back = true;
    for (int c = 0; c < 3; ++c) back = back && box.V(box.F(f, c), 2) < -19;
    if (!back) keep.push_back(f);
  }
  face.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t f = 0; f < keep.size(); ++f) face.F.row(static_cast<Eigen::Index>(f)) = box.F.row(keep[f]);
  const TriMesh head = closed_head(face, 50.0);
  std::map<std::pair<int, int>, int> edges;
  double volume = 0;
  for (int f = 0; f < head.num_faces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int a = head.F(f, c), b = head.F(f, (c + 1) % 3);
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
    volume += head.V.row(head.F(f, 0)).dot(head.V.row(head.F(f, 1)).cross(head.V.row(head.F(f, 2)))) / 6;
  }
  for (const auto& [e, n] : edges) EXPECT_EQ(n, 2);
  // Box 80 x 100 x 40 plus the dome of depth 50 over its 80 x 100 back: 8 rings, similar
  // rectangles of area A cos^2 t at depth 50 sin t (t = pi/2 m/8), stacked frustums.
  double dome = 0;
  for (int m = 0; m < 8; ++m) {
    const double t1 = M_PI / 2 * m / 8, t2 = M_PI / 2 * (m + 1) / 8;
    const double a1 = 8000 * std::pow(std::cos(t1), 2), a2 = 8000 * std::pow(std::cos(t2), 2);
    dome += 50 * (std::sin(t2) - std::sin(t1)) / 3 * (a1 + a2 + std::sqrt(a1 * a2));
  }
  EXPECT_NEAR(volume, 80.0 * 100 * 40 + dome, 1.0);
  EXPECT_NEAR(head.V.col(2).minCoeff(), -70.0, 1e-9);
}

// Every edge in exactly two triangles, and every connected component with a positive signed
// volume (closed and outward, also where components overlap).
void expect_closed_outward(const TriMesh& m, const char* name) {
  SCOPED_TRACE(name);
  std::map<std::pair<int, int>, int> edges;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = m.F(f, c), b = m.F(f, (c + 1) % 3);
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  const std::vector<int> root = vertex_component_roots(m.F, m.num_vertices());
  int open = 0;
  for (const auto& [e, n] : edges) open += n != 2;
  EXPECT_EQ(open, 0);
  std::map<int, double> volume;
  for (int f = 0; f < m.num_faces(); ++f)
    volume[root[static_cast<std::size_t>(m.F(f, 0))]] +=
        m.V.row(m.F(f, 0)).dot(m.V.row(m.F(f, 1)).cross(m.V.row(m.F(f, 2)))) / 6;
  for (const auto& [r, v] : volume) EXPECT_GT(v, 0.0);
}

// Smallest distance from the vertices of a to the surface of b (brute force).
double clearance_mm(const TriMesh& a, const TriMesh& b) {
  double best = 1e300;
  Eigen::Vector3d bary;
  for (int v = 0; v < a.num_vertices(); ++v)
    for (int f = 0; f < b.num_faces(); ++f) {
      const Eigen::Vector3d p = a.V.row(v).transpose();
      const Eigen::Vector3d q = closest_point_on_triangle(p, b.V.row(b.F(f, 0)).transpose(),
                                                          b.V.row(b.F(f, 1)).transpose(),
                                                          b.V.row(b.F(f, 2)).transpose(), bary);
      best = std::min(best, (p - q).norm());
    }
  return best;
}

const Subject& coarse_subject() {
  static const Subject s = generate_subject(sample_params(21), {AnatomyResolution::coarse(), 0, {}});
  return s;
}

TEST(CtSynthesis, UnionOfComponentsFillsTheirOverlap) {
  // Two boxes overlapping over x in [-4, 4] in one mesh: the even-odd rule cancels the overlap,
  // the union keeps it (at the object's uniform HU).
  const TriMesh a = box_mesh({-12, -6, -6}, {4, 6, 6}), b = box_mesh({-4, -6, -6}, {12, 6, 6});
  TriMesh both;
  both.V.resize(16, 3);
  both.V << a.V, b.V;
  both.F.resize(24, 3);
  both.F << a.F, (b.F.array() + 8).matrix();
  CtSynthesisOptions o = small_options();
  o.noise_sigma_hu = 0;
  o.psf_sigma_mm = 0;
  const SyntheticCt odd =
      synthesize_ct({{both, TissueLabel::Object, TissueKind::Uniform, 200.0}}, o);
  const SyntheticCt uni =
      synthesize_ct({{both, TissueLabel::Object, TissueKind::Uniform, 200.0, true}}, o);
  for (const auto& [x, inside_both] :
       {std::pair{0.0, true}, std::pair{-8.0, false}, std::pair{8.0, false}}) {
    const Eigen::Vector3d c = uni.hu.voxel_coords({x, 0.25, 0.25});
    const int i = static_cast<int>(std::lround(c.x())), j = static_cast<int>(std::lround(c.y())),
              k = static_cast<int>(std::lround(c.z()));
    EXPECT_EQ(uni.hu.at(i, j, k), 200) << x;
    EXPECT_EQ(uni.labels.at(i, j, k), static_cast<std::uint8_t>(TissueLabel::Object)) << x;
    EXPECT_EQ(odd.hu.at(i, j, k), inside_both ? -1000 : 200) << x;
  }
}

TEST(CtSynthesis, CervicalSpineIsClosedAdultSizedAndClearOfTheJaws) {
  const Subject& s = coarse_subject();
  const CervicalSpine spine = cervical_spine(s);
  ASSERT_EQ(spine.vertebrae.size(), 5u);
  const char* names[] = {"C1", "C2", "C3", "C4", "C5"};
  for (int v = 0; v < 5; ++v) expect_closed_outward(spine.vertebrae[v], names[v]);
  expect_closed_outward(spine.hyoid, "hyoid");
  expect_closed_outward(spine.neck, "neck");
  auto extent = [](const TriMesh& m, int axis) {
    return m.V.col(axis).maxCoeff() - m.V.col(axis).minCoeff();
  };
  // Across the transverse processes: the atlas ~75 mm, C3-C5 ~50-55 mm; C2-C5 descend with 2 mm
  // facet gaps (the dens rises into the atlas); all behind the maxilla (PNS), below Frankfort
  // horizontal.
  EXPECT_NEAR(extent(spine.vertebrae[0], 0), 78.0, 5.0);
  for (int v = 2; v < 5; ++v) EXPECT_NEAR(extent(spine.vertebrae[v], 0), 53.0, 5.0);
  for (int v = 2; v < 5; ++v)
    EXPECT_LT(spine.vertebrae[v].V.col(1).maxCoeff(),
              spine.vertebrae[v - 1].V.col(1).minCoeff() - 1.5);
  for (const TriMesh& v : spine.vertebrae) {
    EXPECT_LT(v.V.col(2).maxCoeff(), s.maxilla.V.col(2).minCoeff() - 20.0);
    EXPECT_LT(v.V.col(1).maxCoeff(), 0.0);
  }
  // Hyoid: 40-50 mm across the greater horns, behind the chin, below the mandible's body.
  EXPECT_NEAR(extent(spine.hyoid, 0), 46.0, 6.0);
  EXPECT_LT(spine.hyoid.V.col(2).maxCoeff(), s.mandible.V.col(2).maxCoeff() - 30.0);
  // Measured clearances: C1 19.8 mm from the mandible (the ramus), the hyoid 21.1 mm.
  for (const TriMesh* m :
       {&spine.vertebrae[0], &spine.vertebrae[1], &spine.vertebrae[2], &spine.hyoid}) {
    EXPECT_GT(clearance_mm(*m, s.mandible), 15.0);
    EXPECT_GT(clearance_mm(*m, s.maxilla), 15.0);
  }
  // The neck holds the column and the hyoid.
  Eigen::AlignedBox3d neck(spine.neck.V.colwise().minCoeff().transpose(),
                           spine.neck.V.colwise().maxCoeff().transpose());
  for (const TriMesh& v : spine.vertebrae)
    EXPECT_TRUE(neck.contains(Eigen::AlignedBox3d(v.V.colwise().minCoeff().transpose(),
                                                  v.V.colwise().maxCoeff().transpose())));
}

TEST(CtSynthesis, HeadRestTouchesTheSkinAndTheTableLiesBehindIt) {
  const Subject& s = coarse_subject();
  const std::vector<CtStructure> plain = subject_ct_structures(s);
  for (const CtStructure& c : plain)
    EXPECT_TRUE(c.label != TissueLabel::OtherBone && c.label != TissueLabel::Object &&
                !c.union_of_components);
  SubjectCtOptions o;
  o.head_rest = true;
  const std::vector<CtStructure> scene = subject_ct_structures(s, o);
  ASSERT_EQ(scene.size(), plain.size() + 2);
  const CtStructure& rest = scene[scene.size() - 2];
  const CtStructure& table = scene.back();
  EXPECT_EQ(rest.label, TissueLabel::Object);
  EXPECT_EQ(rest.kind, TissueKind::Uniform);
  EXPECT_EQ(rest.hu, 150.0);
  EXPECT_EQ(table.hu, 300.0);
  expect_closed_outward(rest.mesh, "rest");
  expect_closed_outward(table.mesh, "table");
  // The head lies on it (its skin 1 mm into the rest's inner surface), the bone well clear of it
  // (measured 17.0 mm from the mandible); the table 5 mm behind the rest.
  EXPECT_LT(clearance_mm(scene[0].mesh, rest.mesh), o.head_rest_options.contact_mm + 0.5);
  EXPECT_GT(clearance_mm(rest.mesh, s.mandible), 10.0);
  EXPECT_GT(clearance_mm(rest.mesh, s.maxilla), 10.0);
  EXPECT_NEAR(table.mesh.V.col(2).maxCoeff(), rest.mesh.V.col(2).minCoeff() - 5.0, 1e-6);
  EXPECT_THROW(head_rest(scene, {.radius_mm = -1}), InvalidArgument);
}

}  // namespace
}  // namespace sculptor
