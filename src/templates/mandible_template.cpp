// The mandible template (issue #16 step A): ArtiSynth dynjaw jaw.obj repaired, turned to the
// model's axes, its bite closed onto the upper teeth of maxilla.obj, the fused lower teeth cut
// off the bone by voxels as separate closed crowns, and the 14 mandible landmarks found by
// geometric rules (docs/plans/real-templates.md §1.2, step A).
//
// Note on the data: dynjaw's rami are cut flat at about 51-52 mm (the CT's field of view):
// there are no condylar heads, coronoid processes or sigmoid notches. The rules below find the
// posterior-top, anterior-top and lowest-top points of each cut ramus under those names.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/mesh_repair.hpp"
#include "sculptor/core/threads.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/core/voxelize.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/templates/real_templates.hpp"
#include "sculptor/volume/surface.hpp"
#include "volume/masks.hpp"

namespace sculptor::templates {
namespace {

using anatomy::Part;
using anatomy::VertexLandmark;
using Eigen::Vector3d;
using volume::detail::Grid;

// Vertex budget of the result (the official model's mandible has 9.5k vertices in all).
constexpr int kBoneVertices = 7000;
constexpr int kCrownVertices = 2500;
// Bite: the lower crowns stop when they first come within this of the upper teeth.
constexpr double kBiteTargetMm = 0.1;
constexpr double kBiteStepDeg = 0.25;
constexpr double kBiteMaxDeg = 15.0;
// Crown split: cervical line = local top of the arch minus a depth from 8 mm (incisors) to
// 6.5 mm (molars); the arch footprint = the upper teeth's footprint widened by an ellipse.
constexpr double kCervicalDepthFrontMm = 8.0;
constexpr double kCervicalDepthBackMm = 6.5;
constexpr double kFootprintLateralMm = 3.0;
constexpr double kFootprintSagittalMm = 6.0;
constexpr double kTopRadiusMm = 3.0;
constexpr double kRamusAboveOcclusalMm = 3.0;
constexpr double kMinCrownMm3 = 15.0;

// dynjaw (x, y, z) -> model (X, Y, Z) = (x, z, -y).
TriMesh read_in_model_axes(const std::filesystem::path& path) {
  SCULPTOR_CHECK(std::filesystem::is_regular_file(path), IoError,
                 "build_mandible_template: {} is missing (dynjaw_dir must hold jaw.obj and maxilla.obj)",
                 path.string());
  TriMesh in = io::read_obj(path);
  TriMesh m;
  m.V.resize(in.V.rows(), 3);
  m.V.col(0) = in.V.col(0);
  m.V.col(1) = in.V.col(2);
  m.V.col(2) = -in.V.col(1);
  m.F = in.F;
  return m;
}

double signed_volume(const TriMesh& m) {
  double v = 0;
  for (int f = 0; f < m.num_faces(); ++f)
    v += m.V.row(m.F(f, 0)).dot(m.V.row(m.F(f, 1)).cross(m.V.row(m.F(f, 2))));
  return v / 6.0;
}

// Undirected edges with a triangle count other than 2 (0 for a closed 2-manifold).
int open_or_nonmanifold_edges(const Eigen::MatrixX3i& F) {
  std::vector<std::pair<long long, int>> e;
  e.reserve(static_cast<std::size_t>(F.rows()) * 3);
  for (int f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const long long a = F(f, c), b = F(f, (c + 1) % 3);
      e.push_back({std::min(a, b) * (1LL << 31) + std::max(a, b), 1});
    }
  std::sort(e.begin(), e.end());
  int bad = 0;
  for (std::size_t i = 0; i < e.size();) {
    std::size_t j = i;
    while (j < e.size() && e[j].first == e[i].first) ++j;
    if (j - i != 2) ++bad;
    i = j;
  }
  return bad;
}

TriMesh concatenate(const std::vector<TriMesh>& parts) {
  TriMesh out;
  int nv = 0, nf = 0;
  for (const auto& p : parts) nv += p.num_vertices(), nf += p.num_faces();
  out.V.resize(nv, 3);
  out.F.resize(nf, 3);
  int ov = 0, of = 0;
  for (const auto& p : parts) {
    out.V.middleRows(ov, p.num_vertices()) = p.V;
    out.F.middleRows(of, p.num_faces()) = p.F.array() + ov;
    ov += p.num_vertices();
    of += p.num_faces();
  }
  return out;
}

// Connected pieces of a mesh as separate meshes, largest (by vertices) first.
std::vector<TriMesh> split_components(const TriMesh& m) {
  const std::vector<int> root = vertex_component_roots(m.F, m.num_vertices());
  std::vector<int> id(static_cast<std::size_t>(m.num_vertices()), -1);
  std::vector<std::vector<int>> faces;
  for (int f = 0; f < m.num_faces(); ++f) {
    const int r = root[static_cast<std::size_t>(m.F(f, 0))];
    if (id[static_cast<std::size_t>(r)] < 0) {
      id[static_cast<std::size_t>(r)] = static_cast<int>(faces.size());
      faces.emplace_back();
    }
    faces[static_cast<std::size_t>(id[static_cast<std::size_t>(r)])].push_back(f);
  }
  std::vector<TriMesh> out;
  for (const auto& fs : faces) out.push_back(submesh(m, fs));
  std::stable_sort(out.begin(), out.end(),
                   [](const TriMesh& a, const TriMesh& b) { return a.num_vertices() > b.num_vertices(); });
  return out;
}

// The upper teeth of maxilla.obj: its small closed pieces below the palate.
TriMesh upper_teeth(const TriMesh& maxilla) {
  std::vector<TriMesh> teeth;
  for (TriMesh& c : split_components(maxilla)) {
    if (c.num_vertices() < 100 || c.num_vertices() > 400) continue;
    if (open_or_nonmanifold_edges(c.F) != 0) continue;
    if (c.V.col(1).mean() > 58.0) continue;  // the conchae (65-77 mm), not teeth (43-57 mm)
    teeth.push_back(std::move(c));
  }
  SCULPTOR_CHECK(!teeth.empty(), FormatError,
                 "build_mandible_template: maxilla.obj has no closed small pieces (upper teeth)");
  return concatenate(teeth);
}

Vector3d rotate_about(const Vector3d& p, const Eigen::Matrix3d& R, const Vector3d& pivot) {
  return pivot + R * (p - pivot);
}

// Signed clearance between the lower crowns (points `lower_pts` of the surface `lower`) turned
// by R about pivot and the fixed upper teeth: the smallest distance of a vertex of one to the
// other surface, negative inside it.
double clearance(const Eigen::MatrixX3d& lower_pts, const TriangleBvh& lower, const TriMesh& upper,
                 const TriangleBvh& upper_bvh, const Eigen::Matrix3d& R, const Vector3d& pivot,
                 int threads) {
  constexpr double kCut = 6.0;
  double best = kCut;
  const Eigen::Matrix3d Rt = R.transpose();
  const int nl = static_cast<int>(lower_pts.rows()), nu = upper.num_vertices();
#pragma omp parallel for num_threads(threads) reduction(min : best) schedule(static)
  for (int i = 0; i < nl + nu; ++i) {
    Vector3d p;
    const TriangleBvh* other;
    if (i < nl) {
      p = rotate_about(lower_pts.row(i).transpose(), R, pivot);
      other = &upper_bvh;
    } else {
      p = rotate_about(upper.V.row(i - nl).transpose(), Rt, pivot);
      other = &lower;
    }
    const auto c = other->closest_point(p, kCut);
    if (c.face < 0) continue;
    const double d = other->inside(p) ? -c.distance : c.distance;
    best = std::min(best, d);
  }
  return best;
}

struct Bite {
  double angle_deg = 0;  // closing rotation about the condyle axis
  double clearance_mm = 0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
};

// The smallest closing rotation about the axis through pivot along `axis` at which the lower
// crowns come within kBiteTargetMm of the upper teeth (scan from -3 deg in kBiteStepDeg steps,
// then bisection on the first step that reaches it).
Bite close_bite(const TriMesh& lower, const Eigen::MatrixX3d& lower_pts, const TriMesh& upper,
                const Vector3d& pivot, Vector3d axis, const Vector3d& incisor, int threads) {
  axis.normalize();
  // Closing lifts the incisors.
  if ((rotate_about(incisor, Eigen::AngleAxisd(0.01, axis).toRotationMatrix(), pivot) - incisor).y() < 0)
    axis = -axis;
  const TriangleBvh lb(lower.V, lower.F), ub(upper.V, upper.F);
  auto rot = [&](double deg) { return Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix(); };
  auto gap = [&](double deg) { return clearance(lower_pts, lb, upper, ub, rot(deg), pivot, threads); };
  double lo = -3.0, g_lo = gap(lo);
  SCULPTOR_CHECK(g_lo > kBiteTargetMm, NumericalError,
                 "build_mandible_template: the teeth touch even with the bite opened 3 deg ({:.2f} mm)", g_lo);
  double hi = lo;
  for (;;) {
    hi = lo + kBiteStepDeg;
    SCULPTOR_CHECK(hi <= kBiteMaxDeg, NumericalError,
                   "build_mandible_template: the lower teeth never reach the upper teeth within {} deg",
                   kBiteMaxDeg);
    if (gap(hi) <= kBiteTargetMm) break;
    lo = hi;
  }
  for (int it = 0; it < 30; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (gap(mid) <= kBiteTargetMm)
      hi = mid;
    else
      lo = mid;
  }
  Bite b;
  b.angle_deg = hi;
  b.R = rot(hi);
  b.clearance_mm = gap(hi);
  return b;
}

// Top of each ramus: the highest bone vertex on side s behind the dentition.
struct Ramus {
  int condylion = -1, coronoid = -1, notch = -1;
};
Ramus ramus_tops(const TriMesh& m, int nb, double side, double z_front) {
  Ramus r;
  double ymax = -1e9;
  for (int i = 0; i < nb; ++i)
    if (side * m.V(i, 0) > 15 && m.V(i, 2) < z_front) ymax = std::max(ymax, m.V(i, 1));
  // The top region: within 4 mm of the highest point; its sagittal extent.
  double z0 = 1e9, z1 = -1e9;
  for (int i = 0; i < nb; ++i)
    if (side * m.V(i, 0) > 15 && m.V(i, 2) < z_front && m.V(i, 1) > ymax - 4)
      z0 = std::min(z0, m.V(i, 2)), z1 = std::max(z1, m.V(i, 2));
  // Condylion: the posterior-top corner (the back 15 %); coronoid tip: the front 35 %.
  const double back = z0 + 0.15 * (z1 - z0), front = z1 - 0.35 * (z1 - z0);
  for (int i = 0; i < nb; ++i) {
    if (side * m.V(i, 0) <= 15 || m.V(i, 2) >= z_front || m.V(i, 1) < ymax - 4) continue;
    if (m.V(i, 2) <= back && (r.condylion < 0 || m.V(i, 1) > m.V(r.condylion, 1))) r.condylion = i;
    if (m.V(i, 2) >= front && (r.coronoid < 0 || m.V(i, 1) > m.V(r.coronoid, 1))) r.coronoid = i;
  }
  SCULPTOR_CHECK(r.condylion >= 0 && r.coronoid >= 0, NumericalError,
                 "build_mandible_template: no ramus top found on the {} side", side > 0 ? "left" : "right");
  // Notch: along the top rim between them (1 mm bins, the highest vertex of each), the lowest.
  const double za = m.V(r.condylion, 2), zb = m.V(r.coronoid, 2);
  const int bins = std::max(1, static_cast<int>(std::floor(zb - za)));
  std::vector<int> top(static_cast<std::size_t>(bins), -1);
  for (int i = 0; i < nb; ++i) {
    if (side * m.V(i, 0) <= 15 || m.V(i, 1) < ymax - 15) continue;
    const double z = m.V(i, 2);
    if (z < za || z >= zb) continue;
    const int b = std::min(bins - 1, static_cast<int>((z - za) / (zb - za) * bins));
    int& t = top[static_cast<std::size_t>(b)];
    if (t < 0 || m.V(i, 1) > m.V(t, 1)) t = i;
  }
  for (int t : top)
    if (t >= 0 && (r.notch < 0 || m.V(t, 1) < m.V(r.notch, 1))) r.notch = t;
  if (r.notch < 0) r.notch = r.coronoid;
  return r;
}

}  // namespace

anatomy::BoneTemplate build_mandible_template(const std::filesystem::path& dynjaw_dir,
                                              const BoneTemplateOptions& options, MandibleBuildInfo* info) {
  SCULPTOR_CHECK(options.voxel_mm > 0.1 && options.voxel_mm <= 2.0, InvalidArgument,
                 "BoneTemplateOptions::voxel_mm must be in (0.1, 2] mm (got {})", options.voxel_mm);
  const int threads = thread_count(options.threads);
  const double h = options.voxel_mm;

  // 1. The jaw, repaired (the flap triangle goes), and the upper teeth, in the model's axes.
  TriMesh jaw = read_in_model_axes(dynjaw_dir / "jaw.obj");
  repair_mesh(jaw);
  SCULPTOR_CHECK(open_or_nonmanifold_edges(jaw.F) == 0 && signed_volume(jaw) > 0, FormatError,
                 "build_mandible_template: {} is not closed after repair", (dynjaw_dir / "jaw.obj").string());
  const TriMesh upper = upper_teeth(read_in_model_axes(dynjaw_dir / "maxilla.obj"));
  const double z_front_of_rami = upper.V.col(2).minCoeff();  // the rami lie behind the upper arch

  // Condyle axis and the first closing of the bite (all of the jaw's top against the teeth).
  const Ramus rl0 = ramus_tops(jaw, jaw.num_vertices(), 1, z_front_of_rami);
  const Ramus rr0 = ramus_tops(jaw, jaw.num_vertices(), -1, z_front_of_rami);
  const Vector3d col0 = jaw.V.row(rl0.condylion), cor0 = jaw.V.row(rr0.condylion);
  const Vector3d pivot = 0.5 * (col0 + cor0), axis = col0 - cor0;
  Eigen::Index incisor_id = 0;
  jaw.V.col(2).maxCoeff(&incisor_id);
  const Vector3d incisor = jaw.V.row(incisor_id);
  std::vector<int> top_ids;
  for (int i = 0; i < jaw.num_vertices(); ++i)
    if (jaw.V(i, 1) > upper.V.col(1).minCoeff() - 12 && jaw.V(i, 2) > z_front_of_rami - 8) top_ids.push_back(i);
  Eigen::MatrixX3d top_pts(static_cast<Eigen::Index>(top_ids.size()), 3);
  for (std::size_t i = 0; i < top_ids.size(); ++i) top_pts.row(static_cast<Eigen::Index>(i)) = jaw.V.row(top_ids[i]);
  const Bite bite1 = close_bite(jaw, top_pts, upper, pivot, axis, incisor, threads);
  for (int i = 0; i < jaw.num_vertices(); ++i)
    jaw.V.row(i) = rotate_about(jaw.V.row(i).transpose(), bite1.R, pivot).transpose();

  // 2. Voxels: the jaw's and the upper teeth's coverage on one grid.
  Vector3d lo = jaw.V.colwise().minCoeff(), hi = jaw.V.colwise().maxCoeff();
  hi.y() = std::max(hi.y(), upper.V.col(1).maxCoeff());
  const int pad = 4;
  VolumeF grid;
  grid.spacing_mm = Vector3d::Constant(h);
  grid.origin_mm = lo - Vector3d::Constant(pad * h);
  for (int a = 0; a < 3; ++a) grid.dims(a) = static_cast<int>(std::ceil((hi(a) - lo(a)) / h)) + 2 * pad + 1;
  VoxelizeOptions vo;
  vo.threads = threads;
  const VolumeF cov = voxel_coverage(jaw, grid, vo);
  const VolumeF ucov = voxel_coverage(upper, grid, vo);
  const Grid g{grid.dims};
  const int nx = g.dims.x(), ny = g.dims.y(), nz = g.dims.z();
  auto col_idx = [&](int i, int k) { return static_cast<std::size_t>(k) * nx + i; };
  const std::size_t ncol = static_cast<std::size_t>(nx) * nz;
  std::vector<int> top(ncol, -1), occl(ncol, -1);  // highest jaw voxel, lowest upper-teeth voxel
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nx; ++i) {
      for (int j = 0; j < ny; ++j) {
        if (cov.at(i, j, k) >= 0.5f) top[col_idx(i, k)] = j;
        if (occl[col_idx(i, k)] < 0 && ucov.at(i, j, k) >= 0.5f) occl[col_idx(i, k)] = j;
      }
    }
  // Footprint: columns within the ellipse (lateral, sagittal) of an upper-tooth column; O there =
  // the lowest upper-tooth voxel within it.
  const int rx = static_cast<int>(std::ceil(kFootprintLateralMm / h)),
            rz = static_cast<int>(std::ceil(kFootprintSagittalMm / h));
  std::vector<int> occl_near(ncol, -1);
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nx; ++i) {
      int best = -1;
      for (int dk = -rz; dk <= rz; ++dk)
        for (int di = -rx; di <= rx; ++di) {
          const int ii = i + di, kk = k + dk;
          if (ii < 0 || ii >= nx || kk < 0 || kk >= nz) continue;
          if (double(di * di) / (rx * rx) + double(dk * dk) / (rz * rz) > 1.0) continue;
          const int o = occl[col_idx(ii, kk)];
          if (o >= 0 && (best < 0 || o < best)) best = o;
        }
      occl_near[col_idx(i, k)] = best;
    }
  // Dentate columns: in the footprint, with jaw under them, not the ramus rising above the teeth.
  const int ramus_rise = static_cast<int>(std::lround(kRamusAboveOcclusalMm / h));
  std::vector<std::uint8_t> dentate(ncol, 0);
  for (std::size_t c = 0; c < ncol; ++c)
    dentate[c] = occl_near[c] >= 0 && top[c] >= 0 && top[c] <= occl_near[c] + ramus_rise;
  // Cervical height per column: the highest dentate top within kTopRadiusMm minus the depth.
  const double z_back = upper.V.col(2).minCoeff(), z_frontmost = upper.V.col(2).maxCoeff();
  const int rt = static_cast<int>(std::ceil(kTopRadiusMm / h));
  std::vector<double> cervical(ncol, std::numeric_limits<double>::infinity());
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nx; ++i) {
      if (!dentate[col_idx(i, k)]) continue;
      int best = -1;
      for (int dk = -rt; dk <= rt; ++dk)
        for (int di = -rt; di <= rt; ++di) {
          const int ii = i + di, kk = k + dk;
          if (ii < 0 || ii >= nx || kk < 0 || kk >= nz || di * di + dk * dk > rt * rt) continue;
          if (dentate[col_idx(ii, kk)]) best = std::max(best, top[col_idx(ii, kk)]);
        }
      const double z = grid.world(i, 0, k).z();
      const double t = std::clamp((z - z_back) / (z_frontmost - z_back), 0.0, 1.0);
      const double depth = kCervicalDepthBackMm + t * (kCervicalDepthFrontMm - kCervicalDepthBackMm);
      cervical[col_idx(i, k)] = grid.world(0, best, 0).y() - depth;
    }
  // Labels: 0 outside, 1 bone, 2 crown.
  std::vector<std::uint8_t> crown(g.n(), 0), inside(g.n(), 0);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::size_t p = g.idx(i, j, k);
        inside[p] = cov.voxels[p] >= 0.5f;
        crown[p] = inside[p] && grid.world(i, j, k).y() > cervical[col_idx(i, k)];
      }

  // 3. One piece per tooth: each component of the crown mask is eroded further (box, up to
  // kMaxErosion voxels, on its own bounding box) until it falls into two or more seeds of at least
  // kSeedVoxels; each seed is split again the same way; the seeds then grow back inside the mask.
  const double voxel_mm3 = h * h * h;
  std::vector<int> tooth(g.n(), 0);
  int n_teeth = 0;
  {
    constexpr int kMaxErosion = 3, kSeedVoxels = 15;
    struct Piece {
      std::vector<std::size_t> voxels;
      int r;
    };
    std::vector<Piece> queue, seeds;
    {
      std::vector<int> labels;
      std::vector<std::size_t> sizes;
      const int n = volume::detail::label_components(g, crown, 1, labels, sizes);
      std::vector<Piece> comps(static_cast<std::size_t>(n));
      for (std::size_t p = 0; p < g.n(); ++p)
        if (labels[p]) comps[static_cast<std::size_t>(labels[p] - 1)].voxels.push_back(p);
      for (auto& c : comps)
        if (c.voxels.size() >= static_cast<std::size_t>(kSeedVoxels)) queue.push_back({std::move(c.voxels), 0});
    }
    while (!queue.empty()) {
      Piece c = std::move(queue.back());
      queue.pop_back();
      Eigen::Vector3i blo = Eigen::Vector3i::Constant(1 << 30), bhi = Eigen::Vector3i::Constant(-1);
      for (std::size_t p : c.voxels) {
        const Eigen::Vector3i q = g.ijk(p);
        blo = blo.cwiseMin(q), bhi = bhi.cwiseMax(q);
      }
      blo.array() -= 1;
      bhi.array() += 1;
      const Grid sg{bhi - blo + Eigen::Vector3i::Ones()};
      std::vector<std::uint8_t> sub(sg.n(), 0);
      auto to_sub = [&](std::size_t p) {
        const Eigen::Vector3i q = g.ijk(p) - blo;
        return sg.idx(q.x(), q.y(), q.z());
      };
      for (std::size_t p : c.voxels) sub[to_sub(p)] = 1;
      bool split = false;
      for (int r = c.r + 1; r <= kMaxErosion && !split; ++r) {
        std::vector<std::uint8_t> er = sub;
        volume::detail::morph(sg, er, r - c.r, false);
        std::vector<int> labels;
        std::vector<std::size_t> sizes;
        const int n = volume::detail::label_components(sg, er, 1, labels, sizes);
        int big = 0;
        for (int l = 1; l <= n; ++l) big += sizes[static_cast<std::size_t>(l)] >= static_cast<std::size_t>(kSeedVoxels);
        if (big == 0) break;
        if (big < 2) continue;
        std::vector<Piece> parts(static_cast<std::size_t>(n));
        for (std::size_t q = 0; q < sg.n(); ++q) {
          if (!labels[q]) continue;
          const Eigen::Vector3i v = sg.ijk(q) + blo;
          parts[static_cast<std::size_t>(labels[q] - 1)].voxels.push_back(g.idx(v.x(), v.y(), v.z()));
        }
        for (auto& pp : parts)
          if (pp.voxels.size() >= static_cast<std::size_t>(kSeedVoxels)) queue.push_back({std::move(pp.voxels), r});
        split = true;
      }
      if (!split) seeds.push_back(std::move(c));
    }
    const int best_count = static_cast<int>(seeds.size());
    std::vector<int> best_labels(g.n(), 0);
    for (int si = 0; si < best_count; ++si)
      for (std::size_t p : seeds[static_cast<std::size_t>(si)].voxels) best_labels[p] = si + 1;
    tooth = best_labels;
    std::vector<std::size_t> front;
    for (std::size_t p = 0; p < g.n(); ++p)
      if (tooth[p]) front.push_back(p);
    volume::detail::grow_by_steps(g, front, 12, [&](std::size_t p, std::size_t q) {
      if (!crown[q] || tooth[q]) return false;
      tooth[q] = tooth[p];
      return true;
    });
    // Crown voxels no seed reached stay bone; teeth below kMinCrownMm3 go back to the bone too.
    std::vector<std::size_t> vol(static_cast<std::size_t>(best_count) + 1, 0);
    for (std::size_t p = 0; p < g.n(); ++p) vol[static_cast<std::size_t>(tooth[p])]++;
    std::vector<int> renum(static_cast<std::size_t>(best_count) + 1, 0);
    for (int c = 1; c <= best_count; ++c)
      if (static_cast<double>(vol[static_cast<std::size_t>(c)]) * voxel_mm3 >= kMinCrownMm3) renum[c] = ++n_teeth;
    for (std::size_t p = 0; p < g.n(); ++p) tooth[p] = renum[static_cast<std::size_t>(tooth[p])];
  }
  // Gaps of one voxel between a crown and the bone, and between two crowns.
  std::vector<std::uint8_t> bone(g.n(), 0);
  for (std::size_t p = 0; p < g.n(); ++p) bone[p] = inside[p] && tooth[p] == 0;
  std::vector<int> tooth_gapped = tooth;
  for (int k = 1; k < nz - 1; ++k)
    for (int j = 1; j < ny - 1; ++j)
      for (int i = 1; i < nx - 1; ++i) {
        const std::size_t p = g.idx(i, j, k);
        if (!tooth[p]) continue;
        const std::size_t nb[6] = {p - 1, p + 1, p - nx, p + nx, p - static_cast<std::size_t>(nx) * ny,
                                   p + static_cast<std::size_t>(nx) * ny};
        for (std::size_t q : nb)
          if (bone[q] || (tooth[q] && tooth[q] < tooth[p])) {
            tooth_gapped[p] = 0;
            break;
          }
      }

  // 4. Surfaces: bone and crowns separately (flying edges, windowed sinc, decimation), repaired.
  // Outside the jaw both fields keep the partial coverage (the outer surface); inside, each is
  // 1-ish on its own voxels and 0 on the other's and on the gaps (binary cut faces).
  VolumeF bone_field = cov, crown_field = cov;
  for (std::size_t p = 0; p < g.n(); ++p) {
    if (inside[p] && !bone[p]) bone_field.voxels[p] = 0.0f;
    if (inside[p] && !tooth_gapped[p]) crown_field.voxels[p] = 0.0f;
  }
  volume::SurfaceOptions so;
  so.iso = 0.5;
  so.target_vertices = kBoneVertices;
  so.largest_component_only = true;
  TriMesh bone_mesh = volume::extract_surface(bone_field, so);
  MeshRepairOptions ro;
  repair_mesh(bone_mesh, ro);
  so.target_vertices = kCrownVertices;
  so.largest_component_only = false;
  so.min_component_area_mm2 = 10.0;
  TriMesh crowns_mesh = volume::extract_surface(crown_field, so);
  repair_mesh(crowns_mesh, ro);
  std::vector<TriMesh> crowns = split_components(crowns_mesh);
  // Crowns in arch order: from the right distal end (-X, back) round to the left.
  auto arch_angle = [&](const TriMesh& c) {
    const Vector3d m = c.V.colwise().mean();
    return std::atan2(m.x(), m.z() - z_back);
  };
  std::sort(crowns.begin(), crowns.end(),
            [&](const TriMesh& a, const TriMesh& b) { return arch_angle(a) < arch_angle(b); });
  std::vector<TriMesh> parts{bone_mesh};
  parts.insert(parts.end(), crowns.begin(), crowns.end());
  TriMesh out = concatenate(parts);
  const int nb = bone_mesh.num_vertices();

  // 5. The bite again on the final crowns (the surfaces moved by the smoothing).
  {
    Eigen::MatrixX3d crown_pts = out.V.bottomRows(out.num_vertices() - nb);
    TriMesh crown_only = concatenate(crowns);
    const Bite bite2 = close_bite(crown_only, crown_pts, upper, pivot, axis,
                                  rotate_about(incisor, bite1.R, pivot), threads);
    for (int i = 0; i < out.num_vertices(); ++i)
      out.V.row(i) = rotate_about(out.V.row(i).transpose(), bite2.R, pivot).transpose();
    spdlog::info("mandible template: bite closed by {:.3f} deg about the condyle axis ({:.3f} + {:.3f}; "
                 "clearance {:.3f} mm), {} crowns, {} bone + {} crown vertices",
                 bite1.angle_deg + bite2.angle_deg, bite1.angle_deg, bite2.angle_deg, bite2.clearance_mm,
                 crowns.size(), nb, out.num_vertices() - nb);
    if (info != nullptr) {
      info->bite_angle_deg = bite1.angle_deg + bite2.angle_deg;
      info->rotation = bite2.R * bite1.R;
      info->pivot = pivot;
      info->bite_clearance_mm = bite2.clearance_mm;
      info->crowns = static_cast<int>(crowns.size());
    }
  }

  // 6. Landmarks on the final mesh (model axes: +X left, +Y up, +Z forward).
  anatomy::BoneTemplate t;
  t.mesh = std::move(out);
  const TriMesh& m = t.mesh;
  auto P = [&](int i) { return Vector3d(m.V.row(i).transpose()); };
  auto add = [&](const char* name, int v) { t.skeletal.push_back({name, Part::Mandible, v}); };
  const double mid_w = 2.5;
  auto midline = [&](int i) { return std::abs(m.V(i, 0)) < mid_w; };
  const double z_front = upper.V.col(2).minCoeff();
  // Infradentale: the highest midline bone point in front, on its labial side.
  int id = -1;
  for (int i = 0; i < nb; ++i)
    if (midline(i) && m.V(i, 2) > z_front && (id < 0 || m.V(i, 1) > m.V(id, 1))) id = i;
  SCULPTOR_CHECK(id >= 0, NumericalError, "build_mandible_template: no midline bone in front");
  {
    const double y_top = m.V(id, 1);
    for (int i = 0; i < nb; ++i)
      if (midline(i) && m.V(i, 1) > y_top - 1.5 && m.V(i, 2) > m.V(id, 2)) id = i;
  }
  int me = -1;
  for (int i = 0; i < nb; ++i)
    if (midline(i) && m.V(i, 2) > z_front && (me < 0 || m.V(i, 1) < m.V(me, 1))) me = i;
  int pg = -1;
  const double y_me = m.V(me, 1), y_id = m.V(id, 1);
  for (int i = 0; i < nb; ++i)
    if (midline(i) && m.V(i, 1) >= y_me && m.V(i, 1) <= y_me + 0.6 * (y_id - y_me) &&
        (pg < 0 || m.V(i, 2) > m.V(pg, 2)))
      pg = i;
  // B point: on the anterior midline contour between Pg and Id, deepest behind the chord.
  int bp = -1;
  {
    const Eigen::Vector2d a(m.V(pg, 2), m.V(pg, 1)), b(m.V(id, 2), m.V(id, 1));
    const Eigen::Vector2d u = (b - a).normalized(), n(u.y(), -u.x());  // n points forward
    const int bins = std::max(1, static_cast<int>((b.y() - a.y()) / 1.5));
    std::vector<int> front(static_cast<std::size_t>(bins), -1);
    for (int i = 0; i < nb; ++i) {
      if (!midline(i) || m.V(i, 1) <= a.y() || m.V(i, 1) >= b.y()) continue;
      const int k = std::min(bins - 1, static_cast<int>((m.V(i, 1) - a.y()) / (b.y() - a.y()) * bins));
      int& f = front[static_cast<std::size_t>(k)];
      if (f < 0 || m.V(i, 2) > m.V(f, 2)) f = i;
    }
    double deepest = std::numeric_limits<double>::infinity();
    for (int f : front) {
      if (f < 0) continue;
      const double d = n.dot(Eigen::Vector2d(m.V(f, 2), m.V(f, 1)) - a);
      if (d < -6.0) continue;  // a bin that caught only the lingual side (B is 1-4 mm deep)
      if (d < deepest) deepest = d, bp = f;
    }
    if (bp < 0) bp = pg;
  }
  // Ramus tops, gonion.
  const double z_rami = m.V.bottomRows(m.num_vertices() - nb).col(2).minCoeff();
  const Ramus rl = ramus_tops(m, nb, 1, z_rami), rr = ramus_tops(m, nb, -1, z_rami);
  auto gonion = [&](double side, int co) {
    // Ramus tangent: from condylion, the posterior-border point leaning back the most; lower-border
    // tangent: from menton, the posterior lower-border point lying lowest in angle.
    int tr = -1, tl = -1;
    double best_r = -1e9, best_l = 1e9;
    const Vector3d c = P(co), e = P(me);
    for (int i = 0; i < nb; ++i) {
      if (side * m.V(i, 0) < 20) continue;
      const Vector3d q = P(i);
      if (q.y() < c.y() - 10) {
        const double s = (c.z() - q.z()) / (c.y() - q.y());
        if (s > best_r) best_r = s, tr = i;
      }
      if (q.z() < e.z() - 30) {
        const double s = (q.y() - e.y()) / (e.z() - q.z());
        if (s < best_l) best_l = s, tl = i;
      }
    }
    SCULPTOR_CHECK(tr >= 0 && tl >= 0, NumericalError, "build_mandible_template: no gonial angle found");
    // Intersection of the two lines in the sagittal (Z, Y) plane.
    const Eigen::Vector2d p1(c.z(), c.y()), d1 = Eigen::Vector2d(m.V(tr, 2), m.V(tr, 1)) - p1;
    const Eigen::Vector2d p2(e.z(), e.y()), d2 = Eigen::Vector2d(m.V(tl, 2), m.V(tl, 1)) - p2;
    Eigen::Matrix2d A;
    A << d1, -d2;
    const Eigen::Vector2d st = A.colPivHouseholderQr().solve(p2 - p1);
    const Eigen::Vector2d x = p1 + st(0) * d1;
    int go = -1;
    double bd = 1e18;
    for (int i = 0; i < nb; ++i) {
      if (side * m.V(i, 0) < 20) continue;
      const double d = (Eigen::Vector2d(m.V(i, 2), m.V(i, 1)) - x).squaredNorm() - 1e-3 * side * m.V(i, 0);
      if (d < bd) bd = d, go = i;
    }
    return go;
  };
  const int gol = gonion(1, rl.condylion), gor = gonion(-1, rr.condylion);
  // Gnathion: the contour point between Pg and Me farthest along the bisector of the facial
  // line's forward normal and the mandibular plane's downward normal.
  int gn = -1;
  {
    const Vector3d go_mid = 0.5 * (P(gol) + P(gor));
    const Eigen::Vector2d mp = Eigen::Vector2d(P(me).z() - go_mid.z(), P(me).y() - go_mid.y()).normalized();
    Eigen::Vector2d down(mp.y(), -mp.x());  // mandibular plane normal, pointing down
    if (down.y() > 0) down = -down;
    const Eigen::Vector2d dir = (down + Eigen::Vector2d(1, 0)).normalized();  // (Z, Y)
    double best = -1e18;
    for (int i = 0; i < nb; ++i) {
      if (!midline(i) || m.V(i, 1) < y_me || m.V(i, 1) > m.V(pg, 1) || m.V(i, 2) < m.V(me, 2)) continue;
      const double s = dir.dot(Eigen::Vector2d(m.V(i, 2), m.V(i, 1)));
      if (s > best) best = s, gn = i;
    }
    if (gn < 0) gn = me;
  }
  // Lower incisor edge: the top of the crowns at the midline.
  int lie = -1;
  for (double w : {3.0, 6.0, 1e9}) {
    for (int i = nb; i < m.num_vertices(); ++i)
      if (std::abs(m.V(i, 0)) < w && m.V(i, 2) > z_front && (lie < 0 || m.V(i, 1) > m.V(lie, 1))) lie = i;
    if (lie >= 0) break;
  }
  SCULPTOR_CHECK(lie >= 0, NumericalError, "build_mandible_template: no lower crowns were split off");
  add("lower_incisor_edge", lie);
  add("infradentale", id);
  add("B_point", bp);
  add("pogonion", pg);
  add("gnathion", gn);
  add("menton", me);
  add("condylion_left", rl.condylion);
  add("condylion_right", rr.condylion);
  add("gonion_left", gol);
  add("gonion_right", gor);
  add("coronoid_tip_left", rl.coronoid);
  add("coronoid_tip_right", rr.coronoid);
  add("sigmoid_notch_left", rl.notch);
  add("sigmoid_notch_right", rr.notch);
  // Condylar heads: bone vertices within 8 mm of condylion, above the sigmoid notch.
  auto head = [&](const Ramus& r) {
    std::vector<int> ids;
    for (int i = 0; i < nb; ++i)
      if ((P(i) - P(r.condylion)).norm() <= 8.0 && m.V(i, 1) >= m.V(r.notch, 1)) ids.push_back(i);
    return Eigen::VectorXi(Eigen::Map<Eigen::VectorXi>(ids.data(), static_cast<Eigen::Index>(ids.size())));
  };
  t.condyle_left = head(rl);
  t.condyle_right = head(rr);
  return t;
}

}  // namespace sculptor::templates
