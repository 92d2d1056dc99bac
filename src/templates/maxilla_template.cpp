// The real maxilla template (issue #16 step A, docs/plans/real-templates.md): ArtiSynth dynjaw
// maxilla.obj cut to the SCULPTOR maxilla's extent, its open sheets closed into one bone solid
// by voxels, its 14 closed teeth kept as separate crowns.
//
// maxilla.obj is 30 pieces (checked by classify below): 16 closed teeth (8 a side; the third
// molars are left out, Subject's maxilla has 14 crowns), the two facial
// halves (alveolus, zygomatic bodies, orbital rims, frontal processes), the palate, four thin
// nasal pieces (the nasal floor of each side, the midline nasal crest and a sheet lying on the
// right palate: no piece is a concha), the two posterior lateral pieces (zygomatic arch and
// temporal region), the vomer/sphenoid piece and fragments. Kept: the halves, the palate, the
// nasal pieces and the lateral pieces in front of a coronal plane `kCutBehindZygionMm` behind
// zygion. Dropped: the vomer/sphenoid, the fragments (< kFragmentVertices) and what lies behind
// the plane.
//
// Closing: the unsigned distance to the kept sheets, thresholded at kBandMm (each sheet becomes
// a plate 2 * kBandMm thick), cut at the plane, a one-voxel morphological close, enclosed
// cavities filled (the space between palate and nasal floor where it is closed; the maxillary
// sinuses are open medially in the data and stay open), the largest piece kept. The surface is
// the zero level of a signed field (kBandMm - distance, clamped to the mask's sign), so that it
// sits at sub-voxel precision kBandMm off the sheets.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/mesh_repair.hpp"
#include "sculptor/core/threads.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "sculptor/templates/real_templates.hpp"
#include "sculptor/volume/surface.hpp"
#include "volume/masks.hpp"

namespace sculptor::templates {
namespace {

using Eigen::Vector3d;
using anatomy::Part;
using anatomy::VertexLandmark;

constexpr double kBandMm = 0.9;               // half the thickness a sheet becomes
constexpr double kCutBehindZygionMm = 10.0;   // the coronal cut behind zygion
constexpr int kFragmentVertices = 60;         // pieces below this are debris
constexpr int kTargetTotalVertices = 17500;   // bone + crowns (the official model's maxilla)
constexpr int kTeethPerSide = 7;  // Subject's crowns a side (the data's third molars are left out)

// One connected piece of maxilla.obj.
struct Piece {
  std::vector<int> faces;
  int vertices = 0;
  int boundary_edges = 0;
  Vector3d lo = Vector3d::Constant(std::numeric_limits<double>::infinity());
  Vector3d hi = -Vector3d::Constant(std::numeric_limits<double>::infinity());
  Vector3d mean = Vector3d::Zero();
};

enum class Role { Tooth, Half, Lateral, Palate, Vomer, Fragment };

std::vector<Piece> split_pieces(const TriMesh& m) {
  const std::vector<int> root = vertex_component_roots(m.F, m.num_vertices());
  std::map<int, int> index;  // root -> piece
  std::vector<Piece> pieces;
  for (int v = 0; v < m.num_vertices(); ++v) {
    auto [it, added] = index.try_emplace(root[v], static_cast<int>(pieces.size()));
    if (added) pieces.emplace_back();
    Piece& p = pieces[it->second];
    const Vector3d q = m.V.row(v).transpose();
    ++p.vertices;
    p.lo = p.lo.cwiseMin(q);
    p.hi = p.hi.cwiseMax(q);
    p.mean += q;
  }
  for (Piece& p : pieces) p.mean /= p.vertices;
  std::map<std::pair<int, int>, int> edges;
  for (int f = 0; f < m.num_faces(); ++f) {
    pieces[index.at(root[m.F(f, 0)])].faces.push_back(f);
    for (int k = 0; k < 3; ++k) {
      const int a = m.F(f, k), b = m.F(f, (k + 1) % 3);
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  }
  for (const auto& [e, n] : edges)
    if (n == 1) ++pieces[index.at(root[e.first])].boundary_edges;
  return pieces;
}

// Roles by shape and place (model axes: +X left, +Y up, +Z forward).
Role classify(const Piece& p) {
  if (p.vertices < kFragmentVertices || p.faces.empty()) return Role::Fragment;
  if (p.boundary_edges == 0) return Role::Tooth;
  const bool one_side = p.lo.x() > -1.0 || p.hi.x() < 1.0;
  const double inner = one_side ? std::min(std::abs(p.lo.x()), std::abs(p.hi.x())) : 0.0;
  if (one_side && inner > 15.0 && p.lo.z() < -40.0) return Role::Lateral;  // reaches behind the condyles
  if (!one_side && p.mean.z() < 0.0 && p.hi.y() > 90.0) return Role::Vomer;  // posterior, high midline
  if (p.vertices > 1500) return Role::Half;
  return Role::Palate;  // palate, nasal floor, nasal crest
}

TriMesh with_faces(const TriMesh& m, const std::vector<int>& faces) { return submesh(m, faces); }


// The closed bone surface of open sheets (see the file comment).
TriMesh close_sheets(const TriMesh& sheets, double cut_z, int target_vertices, const BoneTemplateOptions& o) {
  const double h = o.voxel_mm;
  const double reach = kBandMm + 2.0 * h;  // distances are exact up to here
  Vector3d lo = sheets.V.colwise().minCoeff().transpose(), hi = sheets.V.colwise().maxCoeff().transpose();
  lo.z() = std::max(lo.z(), cut_z);
  const Vector3d pad = Vector3d::Constant(reach + 3.0 * h);
  lo -= pad;
  hi += pad;
  VolumeF field;
  field.spacing_mm = Vector3d::Constant(h);
  field.origin_mm = lo;
  for (int a = 0; a < 3; ++a) field.dims(a) = static_cast<int>(std::ceil((hi(a) - lo(a)) / h)) + 1;
  const volume::detail::Grid g{field.dims};
  std::vector<float> dist(g.n(), std::numeric_limits<float>::infinity());
  // Per triangle, the voxels of its box grown by `reach`; in parallel over slabs of k so that
  // no two threads write one voxel.
  const int nk = field.dims.z();
#pragma omp parallel for schedule(dynamic, 4) num_threads(thread_count(o.threads))
  for (int k = 0; k < nk; ++k) {
    const double zk = lo.z() + k * h;
    for (int f = 0; f < sheets.num_faces(); ++f) {
      const Vector3d a = sheets.V.row(sheets.F(f, 0)), b = sheets.V.row(sheets.F(f, 1)),
                     c = sheets.V.row(sheets.F(f, 2));
      const Vector3d tlo = a.cwiseMin(b).cwiseMin(c).array() - reach, thi = a.cwiseMax(b).cwiseMax(c).array() + reach;
      if (zk < tlo.z() || zk > thi.z()) continue;
      const int i0 = std::max(0, static_cast<int>(std::ceil((tlo.x() - lo.x()) / h)));
      const int i1 = std::min(field.dims.x() - 1, static_cast<int>(std::floor((thi.x() - lo.x()) / h)));
      const int j0 = std::max(0, static_cast<int>(std::ceil((tlo.y() - lo.y()) / h)));
      const int j1 = std::min(field.dims.y() - 1, static_cast<int>(std::floor((thi.y() - lo.y()) / h)));
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) {
          const Vector3d p(lo.x() + i * h, lo.y() + j * h, zk);
          Vector3d bary;
          const double d = (closest_point_on_triangle(p, a, b, c, bary) - p).norm();
          float& slot = dist[g.idx(i, j, k)];
          slot = std::min(slot, static_cast<float>(d));
        }
    }
  }
  std::vector<std::uint8_t> mask(g.n(), 0);
  for (std::size_t p = 0; p < g.n(); ++p) {
    const Vector3d w = field.world(g.ijk(p).x(), g.ijk(p).y(), g.ijk(p).z());
    mask[p] = dist[p] < kBandMm && w.z() >= cut_z ? 1 : 0;
  }
  volume::detail::morph(g, mask, 1, true);
  volume::detail::morph(g, mask, 1, false);
  for (std::size_t p = 0; p < g.n(); ++p)  // the close must not grow past the cut
    if (field.world(0, 0, g.ijk(p).z()).z() < cut_z) mask[p] = 0;
  volume::detail::fill_holes(g, mask, [](int, const std::vector<int>&) { return true; });
  volume::detail::keep_largest_component(g, mask);
  // Signed field: kBandMm - distance where that agrees with the mask, else a small value of
  // the mask's sign (voxels the close or the fill added, or the cut removed).
  const float eps = static_cast<float>(0.05 * h);
  field.voxels.resize(g.n());
  for (std::size_t p = 0; p < g.n(); ++p) {
    const float s = static_cast<float>(kBandMm) - std::min(dist[p], static_cast<float>(reach));
    field.voxels[p] = mask[p] ? std::max(s, eps) : std::min(s, -eps);
  }
  volume::SurfaceOptions so;
  so.iso = 0.0;
  so.smoothing_iterations = 15;
  so.target_vertices = target_vertices;
  so.largest_component_only = true;
  TriMesh bone = volume::extract_surface(field, so);
  SCULPTOR_CHECK(bone.num_vertices() > 0, NumericalError, "maxilla template: the closed sheets gave no surface");
  MeshRepairOptions ro;
  ro.debris_area_fraction = 0.01;  // one bone: any loose bit the decimation left is debris
  repair_mesh(bone, ro);
  return bone;
}

// ---- landmarks --------------------------------------------------------------------------------
struct Landmarker {
  const TriMesh& m;
  int bone_vertices;
  Vector3d at(int v) const { return m.V.row(v).transpose(); }

  // The bone vertex maximising score among those `keep` accepts; -1 when none.
  template <class Keep, class Score>
  int best(Keep&& keep, Score&& score) const {
    int arg = -1;
    double top = -std::numeric_limits<double>::infinity();
    for (int v = 0; v < bone_vertices; ++v) {
      const Vector3d q = at(v);
      if (!keep(q)) continue;
      const double s = score(q);
      if (s > top) top = s, arg = v;
    }
    return arg;
  }
};

int lowest_vertex(const TriMesh& m, int first, int count) {
  int arg = first;
  for (int v = first; v < first + count; ++v)
    if (m.V(v, 1) < m.V(arg, 1)) arg = v;
  return arg;
}

std::vector<VertexLandmark> maxilla_landmarks(const TriMesh& m, int bone_vertices,
                                              const std::vector<int>& tooth_first,
                                              const std::vector<int>& tooth_count) {
  const Landmarker L{m, bone_vertices};
  auto need = [](int v, const char* name) {
    SCULPTOR_CHECK(v >= 0, NumericalError, "maxilla template: no vertex for landmark {}", name);
    return v;
  };
  auto midline = [](const Vector3d& q) { return std::abs(q.x()) < 1.5; };
  double bone_front = -std::numeric_limits<double>::infinity();
  for (int v = 0; v < bone_vertices; ++v) bone_front = std::max(bone_front, m.V(v, 2));
  // Prosthion: the most anterior-inferior midline bone point (45 degrees down and forward)
  // of the front 12 mm.
  const int pr = need(L.best([&](const Vector3d& q) { return midline(q) && q.z() > bone_front - 12.0; },
                             [](const Vector3d& q) { return q.z() - q.y(); }),
                      "prosthion");
  const Vector3d P = L.at(pr);
  // ANS: the most anterior midline point at least 6 mm above prosthion.
  const int ans = need(L.best([&](const Vector3d& q) { return midline(q) && q.y() > P.y() + 6.0; },
                              [](const Vector3d& q) { return q.z(); }),
                       "ANS");
  const Vector3d A = L.at(ans);
  // PNS: the most posterior midline point not higher than 5 mm above ANS.
  const int pns = need(L.best([&](const Vector3d& q) { return midline(q) && q.y() < A.y() + 5.0; },
                              [](const Vector3d& q) { return -q.z(); }),
                       "PNS");
  // A point: of the anterior midline surface between prosthion and ANS (the front vertex per
  // 1 mm height band, within 3 mm of the midline: the decimated mesh has bands with no vertex
  // on the front within 1.5 mm), the one deepest behind the line prosthion-ANS (sagittal view).
  int a_point = -1;
  {
    const Eigen::Vector2d p2(P.y(), P.z()), a2(A.y(), A.z());
    const Eigen::Vector2d t = (a2 - p2).normalized();
    const Eigen::Vector2d nrm(-t.y(), t.x());  // points forward when ANS is above prosthion
    const int bands = static_cast<int>(std::floor(A.y() - P.y()));
    double deepest = -std::numeric_limits<double>::infinity();
    // From 6 mm above prosthion: just above it lies the notch between the interdental bone at
    // prosthion (the palate sheet's tip) and the facial sheet's alveolar crest, behind the
    // incisor crowns, which is not the subspinale concavity.
    for (int b = 6; b + 1 < bands; ++b) {
      const double y0 = P.y() + b, y1 = y0 + 1.0;
      const int front = L.best([&](const Vector3d& q) { return std::abs(q.x()) < 3.0 && q.y() >= y0 && q.y() < y1; },
                               [](const Vector3d& q) { return q.z(); });
      if (front < 0) continue;
      const Vector3d q = L.at(front);
      const double depth = -(Eigen::Vector2d(q.y(), q.z()) - p2).dot(nrm);
      if (depth > deepest) deepest = depth, a_point = front;
    }
  }
  need(a_point, "A_point");
  std::vector<VertexLandmark> out;
  auto add = [&](const std::string& n, int v) { out.push_back({n, Part::Maxilla, v}); };
  add("ANS", ans);
  add("PNS", pns);
  add("A_point", a_point);
  add("prosthion", pr);
  add("upper_incisor_edge", lowest_vertex(m, tooth_first[0], tooth_count[0]));
  const char* sides[] = {"left", "right"};
  for (int s = 0; s < 2; ++s) {
    const double sx = s == 0 ? 1.0 : -1.0;
    const std::string suf = std::string("_") + sides[s];
    // Orbitale: the infraorbital margin is the top of the anterior bone (within 15 mm of the
    // front at that x) for |x| 20..45 mm; orbitale is its lowest point.
    int orb = -1;
    double low = std::numeric_limits<double>::infinity();
    for (double x0 = 20.0; x0 < 45.0; x0 += 1.0) {
      auto in_bin = [&](const Vector3d& q) { return sx * q.x() >= x0 && sx * q.x() < x0 + 1.0; };
      const int fr = L.best(in_bin, [](const Vector3d& q) { return q.z(); });
      if (fr < 0) continue;
      const double zf = L.at(fr).z();
      const int top = L.best([&](const Vector3d& q) { return in_bin(q) && q.z() > zf - 15.0; },
                             [](const Vector3d& q) { return q.y(); });
      if (top >= 0 && L.at(top).y() < low) low = L.at(top).y(), orb = top;
    }
    need(orb, "orbitale");
    const Vector3d O = L.at(orb);
    // Infraorbital foramen (approximate): the anterior-most bone point 8 mm below orbitale,
    // within 2 mm of its x.
    const int iof = need(L.best([&](const Vector3d& q) {
                                  return std::abs(q.x() - O.x()) < 2.0 && std::abs(q.y() - (O.y() - 8.0)) < 1.0;
                                },
                                [](const Vector3d& q) { return q.z(); }),
                         "infraorbital_foramen");
    // Zygomatic buttress: the most lateral bone point over the first molar (within 4 mm of its
    // crown centre front to back) between the ANS level and 12 mm above it.
    const int m1 = s == 0 ? 5 : kTeethPerSide + 5;
    Vector3d c1 = Vector3d::Zero();
    for (int v = tooth_first[m1]; v < tooth_first[m1] + tooth_count[m1]; ++v) c1 += L.at(v);
    c1 /= tooth_count[m1];
    const int zb = need(L.best([&](const Vector3d& q) {
                                 return sx * q.x() > 0 && std::abs(q.z() - c1.z()) < 4.0 && q.y() > A.y() &&
                                        q.y() < A.y() + 12.0;
                               },
                               [&](const Vector3d& q) { return sx * q.x(); }),
                        "zygomatic_buttress");
    // Zygion: the most lateral bone point (the bone ends 10 mm behind the arch's zygion).
    const int zy = need(L.best([](const Vector3d&) { return true; }, [&](const Vector3d& q) { return sx * q.x(); }),
                        "zygion");
    add("orbitale" + suf, orb);
    add("infraorbital_foramen" + suf, iof);
    add("zygomatic_buttress" + suf, zb);
    add("upper_first_molar_cusp" + suf, lowest_vertex(m, tooth_first[m1], tooth_count[m1]));
    add("zygion" + suf, zy);
  }
  // Subject::skeletal's order (generate.cpp find_ids): the sides interleave per name.
  static const char* order[] = {"ANS", "PNS", "A_point", "prosthion", "upper_incisor_edge",
                                "orbitale_left", "infraorbital_foramen_left", "zygomatic_buttress_left",
                                "upper_first_molar_cusp_left", "zygion_left", "orbitale_right",
                                "infraorbital_foramen_right", "zygomatic_buttress_right",
                                "upper_first_molar_cusp_right", "zygion_right"};
  std::vector<VertexLandmark> sorted;
  for (const char* n : order)
    for (const VertexLandmark& l : out)
      if (l.name == n) sorted.push_back(l);
  return sorted;
}

}  // namespace

anatomy::BoneTemplate build_maxilla_template(const std::filesystem::path& dynjaw_dir,
                                             const BoneTemplateOptions& options) {
  SCULPTOR_CHECK(options.voxel_mm > 0.1 && options.voxel_mm <= 2.0, InvalidArgument,
                 "BoneTemplateOptions::voxel_mm must be in (0.1, 2] mm, got {}", options.voxel_mm);
  const auto path = dynjaw_dir / "maxilla.obj";
  const TriMesh src = read_dynjaw_mesh(path);

  const std::vector<Piece> pieces = split_pieces(src);
  std::vector<const Piece*> teeth, kept, lateral;
  int halves = 0, palate_like = 0, vomer = 0;
  for (const Piece& p : pieces) {
    switch (classify(p)) {
      case Role::Tooth: teeth.push_back(&p); break;
      case Role::Half: ++halves, kept.push_back(&p); break;
      case Role::Lateral: lateral.push_back(&p), kept.push_back(&p); break;
      case Role::Palate: ++palate_like, kept.push_back(&p); break;
      case Role::Vomer: ++vomer; break;
      case Role::Fragment: break;
    }
  }
  SCULPTOR_CHECK(teeth.size() == 2 * (kTeethPerSide + 1) && halves == 2 && lateral.size() == 2 && vomer == 1 &&
                     palate_like >= 1,
                 FormatError,
                 "{}: expected ArtiSynth's dynjaw maxilla (16 closed teeth, 2 halves, 2 lateral pieces, "
                 "1 vomer, palate), found {} teeth, {} halves, {} lateral, {} vomer, {} palate pieces",
                 path.string(), teeth.size(), halves, lateral.size(), vomer, palate_like);

  // Zygion of the arch: the most lateral point of the lateral pieces in the front half of their
  // front-to-back extent (behind it lies the temporal region, as lateral as the arch).
  double cut_z = 0.0;
  for (const Piece* p : lateral) {
    const double z_mid = 0.5 * (p->lo.z() + p->hi.z());
    const double sx = p->mean.x() > 0 ? 1.0 : -1.0;
    int arg = -1;
    for (int f : p->faces)
      for (int k = 0; k < 3; ++k) {
        const int v = src.F(f, k);
        if (src.V(v, 2) >= z_mid && (arg < 0 || sx * src.V(v, 0) > sx * src.V(arg, 0))) arg = v;
      }
    cut_z += 0.5 * (src.V(arg, 2) - kCutBehindZygionMm);
  }

  // Teeth: left (+X) then right, each from the midline back (by how far forward they are).
  std::vector<const Piece*> left, right;
  for (const Piece* t : teeth) (t->mean.x() > 0 ? left : right).push_back(t);
  SCULPTOR_CHECK(left.size() == kTeethPerSide + 1 && right.size() == kTeethPerSide + 1, FormatError,
                 "{}: expected 8 teeth a side, found {} left and {} right", path.string(), left.size(),
                 right.size());
  auto forward_first = [](const Piece* a, const Piece* b) { return a->mean.z() > b->mean.z(); };
  std::sort(left.begin(), left.end(), forward_first);
  std::sort(right.begin(), right.end(), forward_first);
  left.pop_back();  // the third molars: Subject's maxilla has 7 crowns a side
  right.pop_back();
  std::vector<TriMesh> crowns;
  int crown_vertices = 0;
  for (const auto* side : {&left, &right})
    for (const Piece* t : *side) {
      TriMesh c = with_faces(src, t->faces);
      MeshRepairOptions ro;
      ro.debris_area_fraction = 0.0;
      repair_mesh(c, ro);
      crown_vertices += c.num_vertices();
      crowns.push_back(std::move(c));
    }

  std::vector<int> sheet_faces;
  for (const Piece* p : kept) sheet_faces.insert(sheet_faces.end(), p->faces.begin(), p->faces.end());
  std::sort(sheet_faces.begin(), sheet_faces.end());
  const TriMesh sheets = with_faces(src, sheet_faces);
  TriMesh bone = close_sheets(sheets, cut_z, std::max(2000, kTargetTotalVertices - crown_vertices), options);

  std::vector<TriMesh> parts{bone};
  parts.insert(parts.end(), crowns.begin(), crowns.end());
  anatomy::BoneTemplate out;
  out.mesh = concatenate(parts);
  std::vector<int> first, count;
  int v0 = bone.num_vertices();
  for (const TriMesh& c : crowns) first.push_back(v0), count.push_back(c.num_vertices()), v0 += c.num_vertices();
  out.skeletal = maxilla_landmarks(out.mesh, bone.num_vertices(), first, count);
  return out;
}

}  // namespace sculptor::templates
