// One subject: layout of the key points, the three parts, landmarks as fixed vertex ids.
#include <algorithm>
#include <array>
#include <map>
#include <mutex>

#include "anatomy/generate_real.hpp"
#include "anatomy/geometry.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/threads.hpp"

namespace sculptor::anatomy {

using detail::Vector3d;

namespace {

detail::Layout make_layout(const AnatomyParams& p) {
  detail::Layout lay;
  lay.p = p;
  const double y = kFossaHeightMm, z = kSella.z() - kFossaBehindSellaMm;
  lay.co_left = {0.5 * p.bicondylar_width_mm, y, z};
  lay.co_right = {-0.5 * p.bicondylar_width_mm, y, z};
  const Vector3d sn = kNasion - kSella;
  const double th_b = std::atan2(sn.y(), sn.z()) - detail::rad(p.mandibular_plane_deg);
  const double th_r = th_b + detail::rad(p.gonial_angle_deg);
  lay.body_dir = {0, std::sin(th_b), std::cos(th_b)};
  lay.ramus_dir = {0, std::sin(th_r), std::cos(th_r)};
  const double dx = 0.5 * (p.bicondylar_width_mm - p.bigonial_width_mm);
  const double rh = std::sqrt(p.ramus_height_mm * p.ramus_height_mm - dx * dx);
  lay.go_left = lay.co_left - rh * lay.ramus_dir;
  lay.go_left.x() = 0.5 * p.bigonial_width_mm;
  lay.go_right = lay.go_left;
  lay.go_right.x() = -lay.go_left.x();
  return lay;
}

struct Ids {
  std::vector<VertexLandmark> skeletal, facial;
  Eigen::VectorXi ibug68, condyle_left, condyle_right;
};

Eigen::Vector3d vpos(const TriMesh& m, int i) { return m.V.row(i).transpose(); }

int nearest(const TriMesh& m, const Vector3d& target, int first, int last) {
  int best = first;
  double bd = 1e300;
  for (int i = first; i < last; ++i) {
    const double d = (vpos(m, i) - target).squaredNorm();
    if (d < bd) { bd = d; best = i; }
  }
  return best;
}
// Face vertex closest to (X, Y) in frontal projection, among vertices facing forward.
int nearest_front(const TriMesh& f, double X, double Y) {
  int best = 0;
  double bd = 1e300;
  for (int i = 0; i < f.num_vertices(); ++i) {
    const Vector3d q = vpos(f, i);
    if ((q - detail::face_center()).normalized().z() < 0.25) continue;
    const double d = (q.x() - X) * (q.x() - X) + (q.y() - Y) * (q.y() - Y) - 0.02 * q.z();
    if (d < bd) { bd = d; best = i; }
  }
  return best;
}

struct Built {
  detail::Layout lay;
  TriMesh mandible, maxilla, face;
};

Built build(const AnatomyParams& p, const AnatomyOptions& opt, const Ids* ids) {
  const int threads = thread_count(opt.threads);
  Built b;
  b.lay = make_layout(p);
  const auto sg = detail::maxilla_grid(opt.resolution.maxilla_vertices);
  const auto mg = detail::mandible_grid(opt.resolution.mandible_vertices);
  const auto fg = detail::face_grid(opt.resolution.face_vertices);
  detail::place_maxilla(b.lay, sg, detail::maxilla_a_point(sg));
  b.maxilla = detail::build_maxilla(b.lay, sg, threads);
  b.mandible = detail::build_mandible(b.lay, mg, threads);
  // Face inputs: the bony points (from the ids when known, from the template search else).
  detail::FaceInputs in;
  const int nmb = mg.bone_vertices(), nxb = sg.rings * sg.segments + 2;
  auto md = [&](int i, int j) { return vpos(b.mandible, mg.vertex(i, j, true)); };
  const int mid = mg.nu / 2;
  in.nasion = kNasion;
  in.glabella = kNasion + Vector3d(0, 12, 1);
  in.a_point = vpos(b.maxilla, detail::maxilla_a_point(sg));
  in.ans = in.a_point + Vector3d(0, 6, 0);
  in.upper_incisor_edge = b.lay.teeth.upper[0].tip();
  in.lower_incisor_edge = b.lay.teeth.lower[0].tip();
  in.prosthion = b.lay.teeth.upper[0].cervix();
  in.infradentale = md(mid, mg.nv - 1);
  in.b_point = md(mid, detail::mandible_row_of(mg, 0.58));
  in.pogonion = md(mid, detail::mandible_row_of(mg, 0.24));
  in.menton = md(mid, 0);
  in.gonion_l = md(0, 0);
  in.gonion_r = md(mg.nu - 1, 0);
  in.molar_l = b.lay.teeth.upper[5].center;
  in.molar_r = b.lay.teeth.upper[12].center;
  if (ids) {
    for (const auto& l : ids->skeletal)
      if (l.name == "zygion_left") in.zygion_l = vpos(b.maxilla, l.vertex);
      else if (l.name == "zygion_right") in.zygion_r = vpos(b.maxilla, l.vertex);
  } else {
    int il = 0, ir = 0;
    for (int i = 0; i < nxb; ++i) {
      if (b.maxilla.V(i, 0) > b.maxilla.V(il, 0)) il = i;
      if (b.maxilla.V(i, 0) < b.maxilla.V(ir, 0)) ir = i;
    }
    in.zygion_l = vpos(b.maxilla, il);
    in.zygion_r = vpos(b.maxilla, ir);
  }
  (void)nmb;
  b.face = detail::build_face(b.lay, fg, b.mandible, b.maxilla, in, threads);
  return b;
}

// Landmark vertex ids, found once per resolution on the default (template) subject.
Ids find_ids(const AnatomyOptions& opt) {
  Built t = build(AnatomyParams{}, opt, nullptr);
  const auto sg = detail::maxilla_grid(opt.resolution.maxilla_vertices);
  const auto mg = detail::mandible_grid(opt.resolution.mandible_vertices);
  const int nmb = mg.bone_vertices(), nxb = sg.rings * sg.segments + 2;
  const int kc = detail::kCrownVertices;
  Ids ids;
  auto sk = [&](const std::string& n, Part part, int v) { ids.skeletal.push_back({n, part, v}); };
  const TriMesh& mx = t.maxilla;
  const AnatomyParams p;
  const double y_ans = kNasion.y() - p.upper_face_height_mm, zs = t.lay.maxilla_shift_z;
  // Maxilla (15).
  int ans = 0, pns = 0, pr = 0;
  for (int i = 0; i < nxb; ++i) {
    const Vector3d q = vpos(mx, i);
    if (std::abs(q.x()) > 1.5) continue;
    if (std::abs(q.y() - y_ans) < 3 && q.z() > mx.V(ans, 2)) ans = i;
    if (std::abs(q.y() - (y_ans - 4)) < 4 && q.z() < mx.V(pns, 2)) pns = i;
    // Prosthion: the most anterior midline point of the alveolar process (below A-point).
    if (q.y() < y_ans - 12 && (mx.V(pr, 1) >= y_ans - 12 || q.z() > mx.V(pr, 2))) pr = i;
  }
  sk("ANS", Part::Maxilla, ans);
  sk("PNS", Part::Maxilla, pns);
  sk("A_point", Part::Maxilla, detail::maxilla_a_point(sg));
  sk("prosthion", Part::Maxilla, pr);
  sk("upper_incisor_edge", Part::Maxilla, nxb + kc - 1);
  const char* sides[] = {"left", "right"};
  for (int s = 0; s < 2; ++s) {
    const double sx = s == 0 ? 1.0 : -1.0;
    const std::string suf = std::string("_") + sides[s];
    sk("orbitale" + suf, Part::Maxilla, nearest(mx, {sx * 27, -1.5, 5 - 9 + zs}, 0, nxb));
    sk("infraorbital_foramen" + suf, Part::Maxilla, nearest(mx, {sx * 24, -9, 5 - 4 + zs}, 0, nxb));
    sk("zygomatic_buttress" + suf, Part::Maxilla,
       nearest(mx, {sx * 45, y_ans + 8, 5 - 22 + zs}, 0, nxb));
    sk("upper_first_molar_cusp" + suf, Part::Maxilla, nxb + (s == 0 ? 5 : 12) * kc + kc - 1);
    int z = 0;
    for (int i = 0; i < nxb; ++i)
      if (sx * mx.V(i, 0) > sx * mx.V(z, 0)) z = i;
    sk("zygion" + suf, Part::Maxilla, z);
  }
  // Mandible (14).
  const int mid = mg.nu / 2;
  auto mv = [&](int i, int j) { return mg.vertex(i, j, true); };
  sk("lower_incisor_edge", Part::Mandible, nmb + kc - 1);
  sk("infradentale", Part::Mandible, mv(mid, mg.nv - 1));
  sk("B_point", Part::Mandible, mv(mid, detail::mandible_row_of(mg, 0.58)));
  sk("pogonion", Part::Mandible, mv(mid, detail::mandible_row_of(mg, 0.24)));
  sk("gnathion", Part::Mandible, mv(mid, detail::mandible_row_of(mg, 0.08)));
  sk("menton", Part::Mandible, mv(mid, 0));
  for (int s = 0; s < 2; ++s) {
    const std::string suf = std::string("_") + sides[s];
    const int col0 = s == 0 ? 0 : mg.nu - 1;
    auto col = [&](double u) { return detail::mandible_col_of(mg, s == 0 ? u : 1.0 - u); };
    sk("condylion" + suf, Part::Mandible, mv(col0, mg.nv - 1));
    sk("gonion" + suf, Part::Mandible, mv(col0, 0));
    sk("coronoid_tip" + suf, Part::Mandible, mv(col(0.062), mg.nv - 1));
    sk("sigmoid_notch" + suf, Part::Mandible, mv(col(0.042), mg.nv - 1));
  }
  // Condylar heads: every bone vertex of the head region on both sheets.
  std::vector<int> cl, cr;
  for (int j = detail::mandible_row_of(mg, 0.8); j < mg.nv; ++j)
    for (int i = 0; i < mg.nu; ++i) {
      const int iu = std::min(i, mg.nu - 1 - i);
      if (iu > detail::mandible_col_of(mg, 0.022)) continue;
      for (bool lat : {true, false}) {
        const int v = mg.vertex(i, j, lat);
        auto& dst = i < mg.nu / 2 ? cl : cr;
        if (std::find(dst.begin(), dst.end(), v) == dst.end()) dst.push_back(v);
      }
    }
  ids.condyle_left = Eigen::Map<Eigen::VectorXi>(cl.data(), static_cast<Eigen::Index>(cl.size()));
  ids.condyle_right = Eigen::Map<Eigen::VectorXi>(cr.data(), static_cast<Eigen::Index>(cr.size()));
  // Face (15) and iBUG 68.
  const TriMesh& f = t.face;
  const double y_n = kNasion.y(), y_sn = y_ans - 2, y_sto = t.lay.teeth.upper[0].tip().y() + 2;
  const double y_eye = y_n - 10, y_me = vpos(t.mandible, mv(mid, 0)).y();
  auto fl = [&](const std::string& n, int v) { ids.facial.push_back({n, Part::Face, v}); };
  auto midline_extreme = [&](double y0, double y1, bool max_z) {
    int best = -1;
    for (int i = 0; i < f.num_vertices(); ++i) {
      const Vector3d q = vpos(f, i);
      if (std::abs(q.x()) > 1.0 || q.y() < y0 || q.y() > y1 || q.z() < -30) continue;
      if (best < 0 || (max_z ? q.z() > f.V(best, 2) : q.z() < f.V(best, 2))) best = i;
    }
    return best < 0 ? nearest_front(f, 0, 0.5 * (y0 + y1)) : best;
  };
  const int prn = midline_extreme(y_sn, y_n - 10, true);
  const int ls = midline_extreme(y_sto + 1, y_sn - 3, true);
  const int li = midline_extreme(y_sto - 10, y_sto - 1, true);
  const int pg = midline_extreme(y_me, y_sto - 16, true);
  const int sb = midline_extreme(f.V(pg, 1), f.V(li, 1), false);
  fl("soft_nasion", nearest_front(f, 0, y_n));
  fl("pronasale", prn);
  fl("subnasale", nearest_front(f, 0, y_sn - 1));
  fl("labrale_superius", ls);
  fl("stomion", nearest_front(f, 0, y_sto));
  fl("labrale_inferius", li);
  fl("soft_B", sb);
  fl("soft_pogonion", pg);
  fl("soft_menton", nearest(f, vpos(t.mandible, mv(mid, 0)) + Vector3d(0, -7, 0), 0, f.num_vertices()));
  fl("exocanthion_left", nearest_front(f, 45, y_eye - 0.5));
  fl("exocanthion_right", nearest_front(f, -45, y_eye - 0.5));
  fl("endocanthion_left", nearest_front(f, 17, y_eye - 0.5));
  fl("endocanthion_right", nearest_front(f, -17, y_eye - 0.5));
  fl("cheilion_left", nearest_front(f, 25, y_sto));
  fl("cheilion_right", nearest_front(f, -25, y_sto));
  // iBUG 68 (Multi-PIE layout, subject's right = image left = -X first).
  std::vector<std::array<double, 2>> xy;
  for (int k = 0; k <= 16; ++k) {
    const double a = detail::kPi * k / 16.0;
    xy.push_back({-64 * std::cos(a), (y_eye - 8) - (y_eye - 8 - y_me - 4) * std::pow(std::sin(a), 1.2)});
  }
  for (int k = 0; k < 5; ++k) xy.push_back({-48 + 8.5 * k, y_eye + 11 + 2.0 * std::sin(detail::kPi * k / 4)});
  for (int k = 0; k < 5; ++k) xy.push_back({14 + 8.5 * k, y_eye + 11 + 2.0 * std::sin(detail::kPi * k / 4)});
  const double y_prn = f.V(prn, 1);
  for (int k = 0; k < 4; ++k) xy.push_back({0, (y_eye + 1) + (y_prn - y_eye - 1) * k / 3.0});
  for (int k = -2; k <= 2; ++k) xy.push_back({5.0 * k, y_sn + (std::abs(k) == 2 ? 3.0 : 1.5)});
  const double eye_pts[6][2] = {{-45, -0.5}, {-36, 2.5}, {-26, 2.5}, {-17, -0.5}, {-26, -2.5}, {-36, -2.5}};
  for (const auto& e : eye_pts) xy.push_back({e[0], y_eye + e[1]});
  const double eye_l[6][2] = {{17, -0.5}, {26, 2.5}, {36, 2.5}, {45, -0.5}, {36, -2.5}, {26, -2.5}};
  for (const auto& e : eye_l) xy.push_back({e[0], y_eye + e[1]});
  const double mouth[20][2] = {{-25, 0}, {-16, 4}, {-7, 6.5}, {0, 6}, {7, 6.5}, {16, 4}, {25, 0},
                               {16, -5}, {7, -8}, {0, -8.5}, {-7, -8}, {-16, -5}, {-21, 0},
                               {-8, 1.2}, {0, 1.2}, {8, 1.2}, {21, 0}, {8, -1.2}, {0, -1.2}, {-8, -1.2}};
  for (const auto& m : mouth) xy.push_back({m[0], y_sto + m[1]});
  ids.ibug68.resize(68);
  for (int k = 0; k < 68; ++k) ids.ibug68(k) = nearest_front(f, xy[k][0], xy[k][1]);
  return ids;
}

const Ids& ids_for(const AnatomyOptions& opt) {
  static std::mutex mutex;
  static std::map<std::array<int, 3>, Ids> cache;
  const std::array<int, 3> key{opt.resolution.mandible_vertices, opt.resolution.maxilla_vertices,
                               opt.resolution.face_vertices};
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(key);
  if (it == cache.end()) it = cache.emplace(key, find_ids(opt)).first;
  return it->second;
}

}  // namespace

Subject generate_subject(const AnatomyParams& params, const AnatomyOptions& options) {
  params.validate();
  options.validate();
  if (options.templates) return detail::generate_real_subject(params, options);
  const Ids& ids = ids_for(options);
  Built b = build(params, options, &ids);
  Subject s;
  s.mandible = std::move(b.mandible);
  s.maxilla = std::move(b.maxilla);
  s.face = std::move(b.face);
  s.face.UV = face_uv(options.resolution);
  s.skeletal = ids.skeletal;
  s.facial = ids.facial;
  s.ibug68 = ids.ibug68;
  s.condyle_left = ids.condyle_left;
  s.condyle_right = ids.condyle_right;
  s.params = params;
  s.resolution = options.resolution;
  return s;
}

Eigen::Vector3d landmark_position(const Subject& s, const VertexLandmark& l) {
  const TriMesh& m = l.part == Part::Mandible ? s.mandible : (l.part == Part::Maxilla ? s.maxilla : s.face);
  SCULPTOR_CHECK(l.vertex >= 0 && l.vertex < m.num_vertices(), InvalidArgument,
                 "landmark '{}': vertex {} is outside the {} mesh ({} vertices)", l.name, l.vertex,
                 to_string(l.part), m.num_vertices());
  return m.V.row(l.vertex).transpose();
}

io::LandmarkSet landmark_set(const Subject& s) {
  io::LandmarkSet set;
  std::vector<Vector3d> pts;
  set.names.push_back("sella");
  pts.push_back(s.sella);
  set.names.push_back("nasion");
  pts.push_back(s.nasion);
  for (const auto* list : {&s.skeletal, &s.facial})
    for (const auto& l : *list) {
      set.names.push_back(l.name);
      pts.push_back(landmark_position(s, l));
    }
  set.points.resize(static_cast<Eigen::Index>(pts.size()), 3);
  for (size_t i = 0; i < pts.size(); ++i) set.points.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return set;
}

}  // namespace sculptor::anatomy
