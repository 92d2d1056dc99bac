#include "sculptor/anatomy/ct_synthesis.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/threads.hpp"
#include "sculptor/core/voxelize.hpp"

namespace sculptor::anatomy {
namespace {

// 1-D squared distance transform of f (0 at sources, +inf elsewhere) with sample spacing h.
void edt_1d(const std::vector<double>& f, double h, std::vector<double>& d, std::vector<int>& v,
            std::vector<double>& z) {
  const int n = static_cast<int>(f.size());
  constexpr double kInf = std::numeric_limits<double>::infinity();
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] == kInf) continue;
    while (k >= 0) {
      const double s =
          ((f[q] + q * q * h * h) - (f[v[k]] + v[k] * v[k] * h * h)) / (2 * h * (q - v[k]));
      if (s > z[k]) {
        ++k;
        v[k] = q;
        z[k] = s;
        z[k + 1] = kInf;
        break;
      }
      --k;
    }
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInf;
      z[1] = kInf;
    }
  }
  for (int q = 0; q < n; ++q) {
    if (k < 0) {
      d[q] = kInf;
      continue;
    }
    int j = 0;
    while (z[j + 1] < q * h) ++j;
    d[q] = (q - v[j]) * (q - v[j]) * h * h + f[v[j]];
  }
}

// Deterministic standard normal for voxel `index` (counter-based: a SplitMix64 hash of the seed
// and the index, then Box-Muller), so noise does not depend on the thread count.
double normal_at(std::uint64_t seed, std::uint64_t index) {
  auto mix = [](std::uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
  };
  const std::uint64_t a = mix(seed ^ mix(2 * index)), b = mix(seed ^ mix(2 * index + 1));
  const double u1 = (static_cast<double>(a >> 11) + 0.5) / 9007199254740992.0;
  const double u2 = static_cast<double>(b >> 11) / 9007199254740992.0;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// In-place separable Gaussian blur along `axis` (sigma in voxels).
void blur_axis(VolumeF& v, int axis, double sigma, int threads) {
  if (sigma < 0.05) return;
  const int radius = static_cast<int>(std::ceil(3 * sigma));
  std::vector<float> kernel(2 * radius + 1);
  double sum = 0;
  for (int t = -radius; t <= radius; ++t)
    sum += kernel[t + radius] = static_cast<float>(std::exp(-0.5 * t * t / (sigma * sigma)));
  for (float& w : kernel) w = static_cast<float>(w / sum);
  const int n = v.dims(axis);
  const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
  const std::size_t stride = axis == 0   ? 1
                             : axis == 1 ? static_cast<std::size_t>(v.dims.x())
                                         : static_cast<std::size_t>(v.dims.x()) * v.dims.y();
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int p2 = 0; p2 < v.dims(a2); ++p2) {
    std::vector<float> line(static_cast<std::size_t>(n));
    for (int p1 = 0; p1 < v.dims(a1); ++p1) {
      Eigen::Vector3i idx = Eigen::Vector3i::Zero();
      idx(a1) = p1;
      idx(a2) = p2;
      float* base = v.voxels.data() + v.index(idx.x(), idx.y(), idx.z());
      for (int q = 0; q < n; ++q) line[q] = base[q * stride];
      for (int q = 0; q < n; ++q) {
        float acc = 0;
        for (int t = -radius; t <= radius; ++t)
          acc += kernel[t + radius] * line[std::clamp(q + t, 0, n - 1)];
        base[q * stride] = acc;
      }
    }
  }
}

// The root of every vertex's connected component (core/geometry.hpp).
std::vector<int> component_roots(const TriMesh& m) { return vertex_component_roots(m.F, m.num_vertices()); }

// The triangles `keep` accepts, their vertices renumbered in the order of first use
// (core/geometry.hpp's submesh).
template <class Keep>
TriMesh submesh(const TriMesh& m, Keep keep) {
  std::vector<int> faces;
  for (int f = 0; f < m.num_faces(); ++f)
    if (keep(f)) faces.push_back(f);
  return sculptor::submesh(m, faces);
}

// Coverage of the union of the mesh's (possibly overlapping) components: the largest of theirs.
VolumeF union_coverage(const TriMesh& mesh, const VolumeF& grid, const VoxelizeOptions& options) {
  const std::vector<int> root = component_roots(mesh);
  std::vector<int> roots = root;
  std::sort(roots.begin(), roots.end());
  roots.erase(std::unique(roots.begin(), roots.end()), roots.end());
  VolumeF cover;
  for (int r : roots) {
    const TriMesh part = submesh(mesh, [&](int f) { return root[mesh.F(f, 0)] == r; });
    if (part.num_faces() == 0) continue;
    VolumeF c = voxel_coverage(part, grid, options);
    if (cover.voxels.empty()) {
      cover = std::move(c);
      continue;
    }
    for (std::size_t i = 0; i < c.voxels.size(); ++i)
      cover.voxels[i] = std::max(cover.voxels[i], c.voxels[i]);
  }
  return cover.voxels.empty() ? voxel_coverage(mesh, grid, options) : cover;
}

}  // namespace

void CtSynthesisOptions::validate() const {
  SCULPTOR_CHECK(spacing_mm.allFinite() && spacing_mm.minCoeff() > 0, InvalidArgument,
                 "CtSynthesisOptions.spacing_mm must be positive");
  SCULPTOR_CHECK(dims.x() > 0 && dims.y() > 0 && dims.z() >= 0, InvalidArgument,
                 "CtSynthesisOptions.dims {}x{}x{}: in-plane sizes must be positive, slices >= 0",
                 dims.x(), dims.y(), dims.z());
  SCULPTOR_CHECK(cortical_thickness_mm > 0 && enamel_thickness_mm > 0 && margin_mm >= 0,
                 InvalidArgument, "CtSynthesisOptions: thicknesses must be positive, margin >= 0");
  SCULPTOR_CHECK(psf_sigma_mm >= 0 && noise_sigma_hu >= 0, InvalidArgument,
                 "CtSynthesisOptions: psf_sigma_mm and noise_sigma_hu must be >= 0");
  SCULPTOR_CHECK(metal_radius_mm > 0 && streak_hu >= 0 && streak_decay_mm > 0 && streak_rays >= 1,
                 InvalidArgument,
                 "CtSynthesisOptions: metal_radius_mm, streak_decay_mm > 0, streak_hu >= 0, "
                 "streak_rays >= 1");
  SCULPTOR_CHECK(samples >= 1 && samples <= 16 && threads >= 0, InvalidArgument,
                 "CtSynthesisOptions: samples {} (1..16), threads {} (>= 0)", samples, threads);
}

VolumeF inside_depth_mm(const VolumeU8& mask, int threads) {
  threads = thread_count(threads);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> sq(mask.num_voxels());
  for (std::size_t i = 0; i < sq.size(); ++i) sq[i] = mask.voxels[i] ? kInf : 0.0;
  for (int axis = 0; axis < 3; ++axis) {
    const int n = mask.dims(axis), a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    const std::size_t stride = axis == 0 ? 1
                               : axis == 1
                                   ? static_cast<std::size_t>(mask.dims.x())
                                   : static_cast<std::size_t>(mask.dims.x()) * mask.dims.y();
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int p2 = 0; p2 < mask.dims(a2); ++p2) {
      std::vector<double> f(n), d(n), z(n + 1);
      std::vector<int> v(n);
      for (int p1 = 0; p1 < mask.dims(a1); ++p1) {
        Eigen::Vector3i idx = Eigen::Vector3i::Zero();
        idx(a1) = p1;
        idx(a2) = p2;
        const std::size_t base = mask.index(idx.x(), idx.y(), idx.z());
        for (int q = 0; q < n; ++q) f[q] = sq[base + q * stride];
        edt_1d(f, mask.spacing_mm(axis), d, v, z);
        for (int q = 0; q < n; ++q) sq[base + q * stride] = d[q];
      }
    }
  }
  VolumeF depth;
  depth.dims = mask.dims;
  depth.spacing_mm = mask.spacing_mm;
  depth.origin_mm = mask.origin_mm;
  depth.direction = mask.direction;
  depth.voxels.resize(sq.size());
  for (std::size_t i = 0; i < sq.size(); ++i)
    depth.voxels[i] = std::isinf(sq[i]) ? std::numeric_limits<float>::max()
                                        : static_cast<float>(std::sqrt(sq[i]));
  return depth;
}

SyntheticCt synthesize_ct(const std::vector<CtStructure>& structures, const CtSynthesisOptions& o) {
  o.validate();
  SCULPTOR_CHECK(!structures.empty(), InvalidArgument, "synthesize_ct: no structures given");
  const int threads = thread_count(o.threads);
  // Grid: axial, centred on the scene.
  Eigen::AlignedBox3d box;
  for (const CtStructure& s : structures)
    for (Eigen::Index v = 0; v < s.mesh.V.rows(); ++v) box.extend(s.mesh.V.row(v).transpose());
  SCULPTOR_CHECK(!box.isEmpty(), InvalidArgument, "synthesize_ct: the structures have no vertices");
  VolumeF grid;
  grid.spacing_mm = o.spacing_mm;
  grid.direction = axial_direction();
  grid.dims = o.dims;
  const double height = box.sizes().y();  // k runs along +Y
  if (grid.dims.z() == 0)
    grid.dims.z() = static_cast<int>(std::ceil((height + 2 * o.margin_mm) / o.spacing_mm.z())) + 1;
  const Eigen::Vector3d half =
      grid.direction * o.spacing_mm.cwiseProduct((grid.dims.cast<double>().array() - 1).matrix()) *
      0.5;
  grid.origin_mm = box.center() - half;

  const std::size_t N = grid.num_voxels();
  std::vector<float> hu(N, static_cast<float>(o.hu_air));
  SyntheticCt ct;
  ct.labels.dims = grid.dims;
  ct.labels.spacing_mm = grid.spacing_mm;
  ct.labels.origin_mm = grid.origin_mm;
  ct.labels.direction = grid.direction;
  ct.labels.voxels.assign(N, static_cast<std::uint8_t>(TissueLabel::Air));

  // Structures are composited in label priority, each over what lies beneath it.
  std::vector<const CtStructure*> order;
  for (const CtStructure& s : structures) order.push_back(&s);
  std::stable_sort(order.begin(), order.end(), [](const CtStructure* a, const CtStructure* b) {
    return static_cast<int>(a->label) < static_cast<int>(b->label);
  });
  for (const CtStructure* s : order) {
    // Work in the sub-grid around the structure (plus two voxels): coverage, depth and
    // compositing then cost what the structure occupies, not the whole field of view.
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (Eigen::Index v = 0; v < s->mesh.V.rows(); ++v) {
      const Eigen::Vector3d c = grid.voxel_coords(s->mesh.V.row(v).transpose());
      lo = lo.cwiseMin(c);
      hi = hi.cwiseMax(c);
    }
    Eigen::Vector3i first, last;
    for (int a = 0; a < 3; ++a) {
      first(a) = std::clamp(static_cast<int>(std::floor(lo(a))) - 2, 0, grid.dims(a) - 1);
      last(a) = std::clamp(static_cast<int>(std::ceil(hi(a))) + 2, 0, grid.dims(a) - 1);
    }
    if ((last - first).minCoeff() < 0) continue;
    VolumeF sub = grid;
    sub.dims = last - first + Eigen::Vector3i::Ones();
    sub.origin_mm = grid.world(first.x(), first.y(), first.z());
    const VoxelizeOptions vo{.samples = o.samples, .threads = threads};
    const VolumeF cover = s->union_of_components ? union_coverage(s->mesh, sub, vo)
                                                 : voxel_coverage(s->mesh, sub, vo);
    const std::size_t M = sub.num_voxels();
    const bool layered = s->kind == TissueKind::Bone || s->kind == TissueKind::Tooth;
    VolumeF depth;
    if (layered) {
      VolumeU8 mask;
      mask.dims = sub.dims;
      mask.spacing_mm = sub.spacing_mm;
      mask.voxels.resize(M);
      for (std::size_t i = 0; i < M; ++i) mask.voxels[i] = cover.voxels[i] >= 0.5f;
      depth = inside_depth_mm(mask, threads);
    }
    const double shell =
        s->kind == TissueKind::Bone ? o.cortical_thickness_mm : o.enamel_thickness_mm;
    const double outer = s->kind == TissueKind::Bone ? o.hu_cortical : o.hu_enamel;
    const double inner = s->kind == TissueKind::Bone ? o.hu_cancellous : o.hu_dentine;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int k = 0; k < sub.dims.z(); ++k)
      for (int j = 0; j < sub.dims.y(); ++j)
        for (int i = 0; i < sub.dims.x(); ++i) {
          const std::size_t si = sub.index(i, j, k);
          const float f = cover.voxels[si];
          if (f <= 0.0f) continue;
          double value = s->kind == TissueKind::Uniform ? s->hu : o.hu_soft_tissue;
          if (layered) {
            // Depth of a voxel centre below the surface; partial voxels at the surface are cortex.
            value = depth.voxels[si] <= shell ? outer : inner;
          }
          const std::size_t gi = grid.index(first.x() + i, first.y() + j, first.z() + k);
          hu[gi] = static_cast<float>((1.0 - f) * hu[gi] + f * value);
          if (f >= 0.5f) ct.labels.voxels[gi] = static_cast<std::uint8_t>(s->label);
        }
  }
  // Metal fillings: clipped at the top of the scanner's range.
  for (const Eigen::Vector3d& m : o.metal_centres_mm) {
    const Eigen::Vector3d c = grid.voxel_coords(m);
    const Eigen::Vector3d r = Eigen::Vector3d::Constant(o.metal_radius_mm).cwiseQuotient(o.spacing_mm);
    for (int k = std::max(0, int(std::floor(c.z() - r.z()))); k <= std::min(grid.dims.z() - 1, int(std::ceil(c.z() + r.z()))); ++k)
      for (int j = std::max(0, int(std::floor(c.y() - r.y()))); j <= std::min(grid.dims.y() - 1, int(std::ceil(c.y() + r.y()))); ++j)
        for (int i = std::max(0, int(std::floor(c.x() - r.x()))); i <= std::min(grid.dims.x() - 1, int(std::ceil(c.x() + r.x()))); ++i)
          if ((grid.world(i, j, k) - m).norm() <= o.metal_radius_mm) hu[grid.index(i, j, k)] = 3071.0f;
  }
  VolumeF image = grid;
  image.voxels = std::move(hu);
  for (int axis = 0; axis < 3; ++axis)
    blur_axis(image, axis, o.psf_sigma_mm / o.spacing_mm(axis), threads);
  // Streaks (a reconstruction artefact: in the axial slices that cut a filling).
  if (!o.metal_centres_mm.empty() && o.streak_hu > 0) {
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
    for (int k = 0; k < grid.dims.z(); ++k) {
      std::vector<Eigen::Vector2d> in_slice;  // voxel (i, j) coordinates of the fillings cut
      for (const Eigen::Vector3d& m : o.metal_centres_mm) {
        const Eigen::Vector3d c = grid.voxel_coords(m);
        if (std::abs(c.z() - k) * o.spacing_mm.z() <= o.metal_radius_mm) in_slice.push_back(c.head<2>());
      }
      if (in_slice.empty()) continue;
      for (int j = 0; j < grid.dims.y(); ++j)
        for (int i = 0; i < grid.dims.x(); ++i) {
          double delta = 0;
          for (std::size_t a = 0; a < in_slice.size(); ++a) {
            const Eigen::Vector2d d = (Eigen::Vector2d(i, j) - in_slice[a]).cwiseProduct(o.spacing_mm.head<2>());
            const double r = d.norm();
            if (r <= o.metal_radius_mm) continue;
            const double phase = 0.5 * o.streak_rays * std::atan2(d.y(), d.x()) + 0.7 * static_cast<double>(a);
            delta += o.streak_hu * std::exp(-r / o.streak_decay_mm) * std::pow(std::abs(std::cos(phase)), 16.0);
            for (std::size_t b = a + 1; b < in_slice.size(); ++b) {  // dark band between two fillings
              const Eigen::Vector2d p = in_slice[a].cwiseProduct(o.spacing_mm.head<2>());
              const Eigen::Vector2d q = in_slice[b].cwiseProduct(o.spacing_mm.head<2>());
              const Eigen::Vector2d x = Eigen::Vector2d(i, j).cwiseProduct(o.spacing_mm.head<2>());
              const double t = std::clamp((x - p).dot(q - p) / std::max(1e-9, (q - p).squaredNorm()), 0.0, 1.0);
              if (t <= 0.0 || t >= 1.0) continue;
              const double dist = (p + t * (q - p) - x).norm();
              delta -= o.streak_hu * std::exp(-0.5 * dist * dist / (1.5 * 1.5)) *
                       std::exp(-(q - p).norm() / (4 * o.streak_decay_mm));
            }
          }
          image.voxels[grid.index(i, j, k)] += static_cast<float>(delta);
        }
    }
  }
  ct.hu.dims = grid.dims;
  ct.hu.spacing_mm = grid.spacing_mm;
  ct.hu.origin_mm = grid.origin_mm;
  ct.hu.direction = grid.direction;
  ct.hu.voxels.resize(N);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(N); ++i) {
    const double noisy =
        image.voxels[i] + o.noise_sigma_hu * normal_at(o.seed, static_cast<std::uint64_t>(i));
    ct.hu.voxels[i] = static_cast<std::int16_t>(std::lround(std::clamp(noisy, -1024.0, 3071.0)));
  }
  return ct;
}

TriMesh closed_head(const TriMesh& face, double back_mm) {
  SCULPTOR_CHECK(face.num_faces() > 0 && back_mm > 0, InvalidArgument,
                 "closed_head: the face has no triangles or back_mm {} <= 0", back_mm);
  // Directed boundary edges: edges of one triangle only.
  std::map<std::pair<int, int>, int> count;
  for (int f = 0; f < face.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = face.F(f, c), b = face.F(f, (c + 1) % 3);
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  std::vector<std::pair<int, int>> boundary;
  for (int f = 0; f < face.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = face.F(f, c), b = face.F(f, (c + 1) % 3);
      if (count[{std::min(a, b), std::max(a, b)}] == 1) boundary.emplace_back(a, b);
    }
  if (boundary.empty()) return face;  // already closed (a face on the real templates)
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& [a, b] : boundary) centroid += face.V.row(a).transpose();
  centroid /= static_cast<double>(boundary.size());
  // A dome, not a cone: rings p = c + (b - c) cos t + d sin t, t in (0, pi/2], from each boundary
  // vertex b to the apex c + d (an ellipsoidal cap, round at the back like a head; a cone's
  // point stood out of the back as sharply as a nose and misled the orientation from anatomy).
  constexpr int kRings = 8;
  std::map<int, int> slot;  // boundary vertex -> index in a ring
  for (const auto& [a, b] : boundary) slot.try_emplace(a, static_cast<int>(slot.size()));
  const int nb = static_cast<int>(slot.size()), nf = static_cast<int>(face.V.rows());
  Eigen::Vector3d apex_pos = centroid;
  apex_pos.z() = face.V.col(2).minCoeff() - back_mm;
  const Eigen::Vector3d d = apex_pos - centroid;
  TriMesh head;
  head.V.resize(nf + (kRings - 1) * nb + 1, 3);
  head.V.topRows(nf) = face.V;
  auto ring_vertex = [&](int ring, int v) { return ring == 0 ? v : nf + (ring - 1) * nb + slot.at(v); };
  for (int ring = 1; ring < kRings; ++ring) {
    const double t = 0.5 * M_PI * ring / kRings;
    for (const auto& [v, i] : slot)
      head.V.row(ring_vertex(ring, v)) =
          (centroid + (face.V.row(v).transpose() - centroid) * std::cos(t) + d * std::sin(t)).transpose();
  }
  const int apex = nf + (kRings - 1) * nb;
  head.V.row(apex) = apex_pos.transpose();
  const Eigen::Index nfaces = face.F.rows() + static_cast<Eigen::Index>(boundary.size()) * (2 * kRings - 1);
  head.F.resize(nfaces, 3);
  head.F.topRows(face.F.rows()) = face.F;
  Eigen::Index row = face.F.rows();
  for (const auto& [a, b] : boundary) {
    for (int ring = 1; ring < kRings; ++ring) {
      head.F.row(row++) << ring_vertex(ring - 1, b), ring_vertex(ring - 1, a), ring_vertex(ring, a);
      head.F.row(row++) << ring_vertex(ring - 1, b), ring_vertex(ring, a), ring_vertex(ring, b);
    }
    head.F.row(row++) << ring_vertex(kRings - 1, b), ring_vertex(kRings - 1, a), apex;
  }
  double volume = 0;  // signed, by the divergence theorem
  for (int f = 0; f < head.num_faces(); ++f)
    volume += head.V.row(head.F(f, 0)).dot(head.V.row(head.F(f, 1)).cross(head.V.row(head.F(f, 2)))) / 6;
  if (volume < 0) head.F.col(1).swap(head.F.col(2));
  return head;
}

namespace {

// Splits a jaw mesh into its largest connected component (the bone) and the rest (crowns).
std::pair<TriMesh, TriMesh> split_bone_and_crowns(const TriMesh& m, std::vector<Eigen::Vector3d>& crown_centres) {
  const std::vector<int> component = component_roots(m);
  std::map<int, std::pair<Eigen::Vector3d, int>> comp;
  for (int v = 0; v < m.num_vertices(); ++v) {
    auto& [sum, n] = comp.try_emplace(component[v], Eigen::Vector3d::Zero(), 0).first->second;
    sum += m.V.row(v).transpose();
    ++n;
  }
  int largest = -1, most = 0;
  for (const auto& [root, c] : comp)
    if (c.second > most) most = c.second, largest = root;
  for (const auto& [root, c] : comp)
    if (root != largest) crown_centres.push_back(c.first / c.second);
  auto extract = [&](bool bone) {
    return submesh(m, [&](int f) { return (component[m.F(f, 0)] == largest) == bone; });
  };
  return {extract(true), extract(false)};
}

}  // namespace

std::vector<CtStructure> subject_ct_structures(const Subject& subject, const SubjectCtOptions& o,
                                               std::vector<Eigen::Vector3d>* metal_centres) {
  std::vector<CtStructure> s;
  // The dome's apex 30 mm behind the most posterior bone (the condyles; with the spine, its
  // spinous processes): the scene, and so the CT's field of view, stays the size of a head.
  CervicalSpine spine;
  if (o.cervical_spine) spine = cervical_spine(subject);
  double back_z =
      std::min(subject.mandible.V.col(2).minCoeff(), subject.maxilla.V.col(2).minCoeff());
  for (const TriMesh& v : spine.vertebrae) back_z = std::min(back_z, v.V.col(2).minCoeff());
  back_z -= 30.0;
  s.push_back({closed_head(subject.face, std::max(10.0, subject.face.V.col(2).minCoeff() - back_z)),
               TissueLabel::SoftTissue, TissueKind::SoftTissue});
  // Bone and crowns as separate structures (bone: cortex over cancellous; crowns: enamel over
  // dentine), both labelled with their jaw. Separate structures also keep a crown that dips into
  // its bone from cancelling it under the even-odd rule of the voxeliser.
  std::vector<Eigen::Vector3d> crowns;
  for (int jaw = 0; jaw < 2; ++jaw) {
    const TriMesh& m = jaw == 0 ? subject.maxilla : subject.mandible;
    const TissueLabel label = jaw == 0 ? TissueLabel::Maxilla : TissueLabel::Mandible;
    const std::size_t before = crowns.size();
    auto [bone, teeth] = split_bone_and_crowns(m, crowns);
    for (std::size_t c = before; c < crowns.size(); ++c)  // toward the occlusal side
      crowns[c].y() += jaw == 0 ? -1.5 : 1.5;
    s.push_back({std::move(bone), label, TissueKind::Bone});
    if (teeth.num_faces() > 0) s.push_back({std::move(teeth), label, TissueKind::Tooth});
  }
  if (o.cervical_spine) {
    s.push_back({std::move(spine.neck), TissueLabel::SoftTissue, TissueKind::SoftTissue});
    for (TriMesh& v : spine.vertebrae)
      s.push_back({std::move(v), TissueLabel::OtherBone, TissueKind::Bone, 0.0, true});
    s.push_back({std::move(spine.hyoid), TissueLabel::OtherBone, TissueKind::Bone});
  }
  if (o.head_rest) {
    HeadRest rest = head_rest(s, o.head_rest_options);
    s.push_back({std::move(rest.rest), TissueLabel::Object, TissueKind::Uniform,
                 o.head_rest_options.rest_hu});
    s.push_back({std::move(rest.table), TissueLabel::Object, TissueKind::Uniform,
                 o.head_rest_options.table_hu});
  }
  if (metal_centres) metal_centres->clear();
  if (o.metal_teeth <= 0) return s;
  std::mt19937_64 rng(o.seed);
  std::shuffle(crowns.begin(), crowns.end(), rng);
  crowns.resize(std::min<std::size_t>(crowns.size(), static_cast<std::size_t>(o.metal_teeth)));
  if (metal_centres) *metal_centres = crowns;
  return s;
}

}  // namespace sculptor::anatomy
