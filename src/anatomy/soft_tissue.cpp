// Soft-tissue thickness at the T-Table landmarks: the norms file, the bone points by named rules
// on landmarks and bone geometry, and the depth along the bone normal to the skin.
#include "sculptor/anatomy/soft_tissue.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/surface_index.hpp"

namespace sculptor::anatomy {

using Eigen::Vector3d;

namespace {

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) out.push_back(trim(field));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

double parse_number(const std::string& s, const std::filesystem::path& path, int line,
                    const char* field) {
  double v = 0.0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  SCULPTOR_CHECK(!s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size() &&
                     std::isfinite(v),
                 FormatError, "{}: line {}: field '{}' is '{}', expected a number",
                 path.string(), line, field, s);
  return v;
}

// "pogonion (pg-pg')" -> base "pogonion", bone "pg", skin "pg'"; no pair -> empty bone/skin.
struct NameParts {
  std::string base, bone, skin;
};
NameParts split_name(const std::string& name) {
  NameParts p;
  p.base = name;
  const auto open = name.find('(');
  const auto close = name.rfind(')');
  if (open == std::string::npos || close == std::string::npos || close < open) return p;
  p.base = trim(name.substr(0, open));
  const std::string inner = name.substr(open + 1, close - open - 1);
  const auto dash = inner.find('-');
  if (dash == std::string::npos) return p;  // "(prosthion)": a note, not an abbreviation pair
  p.bone = trim(inner.substr(0, dash));
  p.skin = trim(inner.substr(dash + 1));
  while (!p.skin.empty() && p.skin.back() == '\'') p.skin.pop_back();  // the prime
  return p;
}

// Ray/line crossings of a mesh: the parameter t of origin + t dir and the triangle's facing.
struct Crossing {
  double t = 0.0;
  bool leaving = false;  // dir . n > 0 (n the triangle's counter-clockwise normal)
  int face = -1;
};
std::vector<Crossing> line_crossings(const TriMesh& mesh, const Vector3d& origin,
                                     const Vector3d& dir) {
  std::vector<Crossing> out;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose();
    const Vector3d e1 = mesh.V.row(mesh.F(f, 1)).transpose() - a;
    const Vector3d e2 = mesh.V.row(mesh.F(f, 2)).transpose() - a;
    const Vector3d q = dir.cross(e2);
    const double det = e1.dot(q);
    if (std::abs(det) < 1e-14) continue;
    const double inv = 1.0 / det;
    const Vector3d s = origin - a;
    const double u = s.dot(q) * inv;
    if (u < 0.0 || u > 1.0) continue;
    const Vector3d r = s.cross(e1);
    const double v = dir.dot(r) * inv;
    if (v < 0.0 || u + v > 1.0) continue;
    out.push_back({e2.dot(r) * inv, det < 0.0, f});
  }
  std::sort(out.begin(), out.end(), [](const Crossing& x, const Crossing& y) { return x.t < y.t; });
  return out;
}

// A jaw split into its bone (the largest connected piece) and its crowns (the other pieces).
struct Jaw {
  TriMesh bone;
  std::unique_ptr<SurfaceIndex> index;
  std::vector<Vector3d> crown_centroid;
  std::vector<double> crown_min_y, crown_max_y;
};
Jaw split_jaw(const TriMesh& mesh) {
  Jaw jaw;
  const auto faces = largest_face_component(mesh.F, mesh.num_vertices());
  jaw.bone = submesh(mesh, faces);
  jaw.index = std::make_unique<SurfaceIndex>(jaw.bone);
  std::vector<bool> in_bone(static_cast<size_t>(mesh.num_vertices()), false);
  for (int f : faces)
    for (int k = 0; k < 3; ++k) in_bone[static_cast<size_t>(mesh.F(f, k))] = true;
  const auto roots = vertex_component_roots(mesh.F, mesh.num_vertices());
  std::map<int, std::vector<int>> pieces;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const int v = mesh.F(f, 0);
    if (!in_bone[static_cast<size_t>(v)]) pieces[roots[static_cast<size_t>(v)]];
  }
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    auto it = pieces.find(roots[static_cast<size_t>(v)]);
    if (it != pieces.end()) it->second.push_back(v);
  }
  for (const auto& [root, verts] : pieces) {
    if (verts.size() < 8) continue;  // a fragment, not a crown
    Vector3d c = Vector3d::Zero();
    double lo = 1e300, hi = -1e300;
    for (int v : verts) {
      c += mesh.V.row(v).transpose();
      lo = std::min(lo, mesh.V(v, 1));
      hi = std::max(hi, mesh.V(v, 1));
    }
    jaw.crown_centroid.push_back(c / static_cast<double>(verts.size()));
    jaw.crown_min_y.push_back(lo);
    jaw.crown_max_y.push_back(hi);
  }
  return jaw;
}

struct Probe {
  Vector3d point, normal;
  bool on_surface = false;
};
// The outermost bone surface on the line target + t dir, |t| <= window (the last crossing that
// leaves the bone); the closest bone point when the line meets none. The normal is the bone's
// interpolated vertex normal there.
Probe project_outward(const Jaw& jaw, const Vector3d& target, const Vector3d& dir,
                      double window = 15.0) {
  const auto crossings = line_crossings(jaw.bone, target, dir);
  std::optional<Vector3d> best;
  for (auto it = crossings.rbegin(); it != crossings.rend(); ++it)
    if (std::abs(it->t) <= window && it->leaving) {
      best = target + it->t * dir;
      break;
    }
  const SurfacePoint sp = jaw.index->closest_point(best ? *best : target);
  return {sp.point, sp.normal, true};
}

Vector3d sagittal(Vector3d v) {
  v.x() = 0.0;
  const double n = v.norm();
  return n > 1e-9 ? Vector3d(v / n) : Vector3d::UnitZ();
}

class Landmarks {
 public:
  explicit Landmarks(const Subject& s) : s_(s) {}
  Vector3d operator()(const std::string& name) const {
    for (const auto& l : s_.skeletal)
      if (l.name == name) return landmark_position(s_, l);
    throw InvalidArgument(fmt::format(
        "ttable_bone_points: the subject has no skeletal landmark '{}' (needed by the T-Table "
        "rules, docs/anatomy.md)",
        name));
  }

 private:
  const Subject& s_;
};

// Crown positions of one side (sx = +1 left, -1 right), front to back (largest z first).
std::vector<int> side_crowns(const Jaw& jaw, double x_mid, double sx) {
  std::vector<int> ids;
  for (size_t i = 0; i < jaw.crown_centroid.size(); ++i)
    if (sx * (jaw.crown_centroid[i].x() - x_mid) > 0) ids.push_back(static_cast<int>(i));
  std::sort(ids.begin(), ids.end(), [&](int a, int b) {
    return jaw.crown_centroid[static_cast<size_t>(a)].z() > jaw.crown_centroid[static_cast<size_t>(b)].z();
  });
  return ids;
}

}  // namespace

std::vector<ThicknessNorm> read_thickness_norms(const std::filesystem::path& path) {
  const std::string text = read_file_bytes(path);
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::vector<ThicknessNorm> rows;
  std::vector<NameParts> parts;
  bool header = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const auto f = split_csv_line(line);
    if (!header) {
      const std::vector<std::string> expected{"landmark", "mean_mm", "sd_mm", "n", "sex", "source"};
      SCULPTOR_CHECK(f == expected, FormatError,
                     "{}: line {}: header is '{}', expected 'landmark,mean_mm,sd_mm,n,sex,source'",
                     path.string(), line_no, trim(line));
      header = true;
      continue;
    }
    SCULPTOR_CHECK(f.size() == 6, FormatError, "{}: line {}: {} fields, expected 6", path.string(),
                   line_no, f.size());
    SCULPTOR_CHECK(!f[0].empty(), FormatError, "{}: line {}: field 'landmark' is empty",
                   path.string(), line_no);
    ThicknessNorm r;
    r.name = f[0];
    r.mean_mm = parse_number(f[1], path, line_no, "mean_mm");
    r.sd_mm = parse_number(f[2], path, line_no, "sd_mm");
    SCULPTOR_CHECK(r.mean_mm > 0.0 && r.sd_mm >= 0.0, FormatError,
                   "{}: line {}: mean_mm {} / sd_mm {}, expected a positive mean and SD >= 0",
                   path.string(), line_no, r.mean_mm, r.sd_mm);
    if (!f[3].empty()) {
      const double n = parse_number(f[3], path, line_no, "n");
      SCULPTOR_CHECK(n >= 1 && n == std::floor(n), FormatError,
                     "{}: line {}: field 'n' is '{}', expected a positive whole number",
                     path.string(), line_no, f[3]);
      r.n = static_cast<int>(n);
    }
    r.sex = f[4];
    r.source = f[5];
    SCULPTOR_CHECK(!r.sex.empty() && !r.source.empty(), FormatError,
                   "{}: line {}: fields 'sex' and 'source' must not be empty", path.string(),
                   line_no);
    NameParts p = split_name(r.name);
    for (const auto& [suffix, side] : {std::pair<const char*, const char*>{" L", "left"}, {" R", "right"}})
      if (p.base.size() > 2 && p.base.compare(p.base.size() - 2, 2, suffix) == 0) {
        p.base = trim(p.base.substr(0, p.base.size() - 2));
        r.side = side;
      }
    rows.push_back(std::move(r));
    parts.push_back(std::move(p));
  }
  SCULPTOR_CHECK(header, FormatError, "{}: empty file, expected the header "
                 "'landmark,mean_mm,sd_mm,n,sex,source'", path.string());
  // Codes: the bone abbreviation, or the skin one where the bone one is shared (ecm2 for sM2 and
  // iM2); rows without a pair take the code of the row with the same base name.
  std::map<std::string, int> bone_uses;
  for (const auto& p : parts)
    if (!p.bone.empty()) ++bone_uses[p.bone];
  std::map<std::string, std::string> code_of_base;
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& p = parts[i];
    if (p.bone.empty()) continue;
    rows[i].code = bone_uses[p.bone] > 1 ? p.skin : p.bone;
    code_of_base.emplace(p.base, rows[i].code);
  }
  // Names the female rows use for a T-Table point under another name.
  code_of_base.emplace("subnasale", "ss");
  for (size_t i = 0; i < rows.size(); ++i)
    if (rows[i].code.empty()) {
      auto it = code_of_base.find(parts[i].base);
      if (it != code_of_base.end()) rows[i].code = it->second;
    }
  return rows;
}

const char* to_string(Side side) {
  switch (side) {
    case Side::Left: return "left";
    case Side::Right: return "right";
    default: return "midline";
  }
}

std::string BonePoint::label() const {
  return side == Side::Midline ? code : code + "_" + to_string(side);
}

std::vector<BonePoint> ttable_bone_points(const Subject& subject) {
  const Landmarks lm(subject);
  const Jaw mandible = split_jaw(subject.mandible);
  const Jaw maxilla = split_jaw(subject.maxilla);
  const Vector3d fwd = Vector3d::UnitZ(), up = Vector3d::UnitY(), left = Vector3d::UnitX();
  std::vector<BonePoint> out;
  auto add = [&](const std::string& code, const std::string& name, Side side, Part part,
                 const Probe& p, bool midline_normal) {
    BonePoint b;
    b.code = code;
    b.name = name;
    b.side = side;
    b.part = part;
    b.position = p.point;
    b.direction = midline_normal ? sagittal(p.normal) : p.normal.normalized();
    out.push_back(std::move(b));
  };
  auto jaw_of = [&](Part part) -> const Jaw& { return part == Part::Maxilla ? maxilla : mandible; };
  // A landmark on the bone: projected along its own (sagittal) normal.
  auto at_landmark = [&](const std::string& lname, Part part, bool midline) {
    const Jaw& jaw = jaw_of(part);
    const SurfacePoint sp = jaw.index->closest_point(lm(lname));
    const Vector3d d = midline ? sagittal(sp.normal) : Vector3d(sp.normal.normalized());
    return project_outward(jaw, sp.point, d, 3.0);
  };

  // Midline.
  const Vector3d a_point = lm("A_point"), prosthion = lm("prosthion"), ans = lm("ANS");
  const double x_mid = a_point.x();
  {
    // n: the subject's nasion, the bony nasion that fixes the model frame (kNasion for the
    // procedural subjects, whose cranium is not a mesh; the maxilla's top lies about 13 mm
    // behind it); direction forward, +Z (the frontal bone at nasion faces forward).
    BonePoint bp;
    bp.code = "n";
    bp.name = "nasion";
    bp.part = Part::Maxilla;
    bp.on_bone = false;
    bp.position = subject.nasion;
    bp.direction = fwd;
    out.push_back(bp);
  }
  add("ss", "subspinale (A point)", Side::Midline, Part::Maxilla,
      at_landmark("A_point", Part::Maxilla, true), true);
  {
    // mp: the midline point halfway between A point and prosthion, on the bone along the
    // sagittal perpendicular of the A-prosthion chord.
    const Vector3d chord = prosthion - a_point;
    Vector3d d = sagittal(Vector3d(0.0, -chord.z(), chord.y()));
    if (d.dot(fwd) < 0) d = -d;
    add("mp", "mid-philtrum", Side::Midline, Part::Maxilla,
        project_outward(maxilla, 0.5 * (a_point + prosthion), d), true);
  }
  {
    // pr / id sit on the alveolar crest, whose normal points along the teeth (and the labial
    // plate beside it faces up-forward on the procedural mandible): the position is the
    // landmark, the direction forward (+Z, horizontal, as lip depths on a lateral cephalogram).
    auto crest = [&](const std::string& lname, Part part) {
      return Probe{jaw_of(part).index->closest_point(lm(lname)).point, fwd, true};
    };
    add("pr", "prosthion", Side::Midline, Part::Maxilla, crest("prosthion", Part::Maxilla), true);
    add("id", "infradentale", Side::Midline, Part::Mandible, crest("infradentale", Part::Mandible), true);
  }
  add("sm", "supramentale (B point)", Side::Midline, Part::Mandible, at_landmark("B_point", Part::Mandible, true), true);
  add("pg", "pogonion", Side::Midline, Part::Mandible, at_landmark("pogonion", Part::Mandible, true), true);
  add("gn", "gnathion", Side::Midline, Part::Mandible, at_landmark("gnathion", Part::Mandible, true), true);
  add("me", "menton", Side::Midline, Part::Mandible, at_landmark("menton", Part::Mandible, true), true);

  // Bilateral.
  const Vector3d infradentale = lm("infradentale");
  for (const Side side : {Side::Left, Side::Right}) {
    const std::string suf = side == Side::Left ? "_left" : "_right";
    const double sx = side == Side::Left ? 1.0 : -1.0;
    const Vector3d lat = sx * left;
    // mio: the front face of the infraorbital rim, 3 mm below orbitale, found along +Z.
    add("mio", "mid-infraorbital", side, Part::Maxilla,
        project_outward(maxilla, lm("orbitale" + suf) - 3.0 * up, fwd, 20.0), false);
    {
      // ac: the lateral piriform rim 8 mm above ANS: the first |x| from the midline (0.5 mm
      // steps) where the maxilla's front surface is within 10 mm behind A point, at least
      // 11 mm (half an adult aperture, ~24 mm; Hwang 2004) where the bone has no aperture.
      const double y = ans.y() + 8.0;
      double x_rim = 11.0;
      for (double x = 0.0; x <= 25.0; x += 0.5) {
        const Vector3d o(x_mid + sx * x, y, a_point.z() - 10.0);
        const auto c = line_crossings(maxilla.bone, o, fwd);
        if (!c.empty() && c.back().t > 0.0) {
          x_rim = std::max(x, 11.0);
          break;
        }
      }
      const Vector3d o(x_mid + sx * x_rim, y, a_point.z() - 10.0);
      // Direction: horizontal, 45 degrees lateral of forward (the alar crease lies lateral and
      // in front of the rim; the procedural maxilla has no rim whose normal could say it).
      Probe p = project_outward(maxilla, o, fwd, 25.0);
      p.normal = Vector3d(sx, 0.0, 1.0).normalized();
      add("ac", "alar curvature (lateral piriform rim)", side, Part::Maxilla, p, false);
    }
    {
      // go: the landmark; direction halfway between the angle's normal and lateral (the T-Table
      // depth at gonion is taken on the lateral face of the angle, not along the border).
      Probe p = at_landmark("gonion" + suf, Part::Mandible, false);
      p.normal = (p.normal.normalized() + lat).normalized();
      add("go", "gonion", side, Part::Mandible, p, false);
    }
    add("zy", "zygion", side, Part::Maxilla, at_landmark("zygion" + suf, Part::Maxilla, false), false);

    // Teeth: the crowns of this side front to back (7 a side: canine 3rd, M1 6th, M2 7th);
    // where a jaw has no separate crowns, positions along the arch from landmarks.
    struct ToothAt {
      Vector3d centre;
      double cervix_y;
    };
    auto tooth = [&](const Jaw& jaw, bool upper, int index, const Vector3d& fallback) {
      const auto ids = side_crowns(jaw, x_mid, sx);
      if (ids.size() == 7) {
        const size_t i = static_cast<size_t>(ids[static_cast<size_t>(index)]);
        return ToothAt{jaw.crown_centroid[i], upper ? jaw.crown_max_y[i] : jaw.crown_min_y[i]};
      }
      return ToothAt{fallback, fallback.y()};
    };
    const Vector3d m1_upper = lm("upper_first_molar_cusp" + suf);
    const Vector3d c_up_fb = prosthion + 0.45 * (m1_upper - prosthion);
    const Vector3d m1_low_fb(m1_upper.x(), infradentale.y(), m1_upper.z());
    const Vector3d c_low_fb = infradentale + 0.45 * (m1_low_fb - infradentale);
    const ToothAt uc = tooth(maxilla, true, 2, c_up_fb);
    const ToothAt um1 = tooth(maxilla, true, 5, m1_upper);
    const ToothAt um2 = tooth(maxilla, true, 6, m1_upper + 0.43 * (m1_upper - c_up_fb));
    const ToothAt lc = tooth(mandible, false, 2, c_low_fb);
    const ToothAt lm1 = tooth(mandible, false, 5, m1_low_fb);
    const ToothAt lm2 = tooth(mandible, false, 6, m1_low_fb + 0.43 * (m1_low_fb - c_low_fb));
    // Labial direction at a canine: horizontal, from the midline at the first molar's depth.
    auto labial = [&](const ToothAt& c, const ToothAt& m1) {
      Vector3d d(c.centre.x() - x_mid, 0.0, c.centre.z() - m1.centre.z());
      return Vector3d(d.normalized());
    };
    // sC / iC: the alveolar bone over the canine root, 6 mm beyond the cervix (about mid-root).
    add("sC", "supra-canine", side, Part::Maxilla,
        project_outward(maxilla, Vector3d(uc.centre.x(), uc.cervix_y + 6.0, uc.centre.z()),
                        labial(uc, um1)),
        false);
    add("iC", "infra-canine", side, Part::Mandible,
        project_outward(mandible, Vector3d(lc.centre.x(), lc.cervix_y - 6.0, lc.centre.z()),
                        labial(lc, lm1)),
        false);
    // sM2 / iM2: the buccal alveolus at the second molar, 4 mm beyond the cervix, laterally.
    add("sM2", "supra-2nd-molar", side, Part::Maxilla,
        project_outward(maxilla, Vector3d(um2.centre.x(), um2.cervix_y + 4.0, um2.centre.z()), lat),
        false);
    add("iM2", "infra-2nd-molar", side, Part::Mandible,
        project_outward(mandible, Vector3d(lm2.centre.x(), lm2.cervix_y - 4.0, lm2.centre.z()), lat),
        false);
    {
      // mr: the ramus centre: halfway from gonion to the sigmoid notch, moved forward by a
      // quarter of condylion -> coronoid tip (the notch is midway between the two), laterally.
      const Vector3d target = 0.5 * (lm("gonion" + suf) + lm("sigmoid_notch" + suf)) +
                              0.25 * (lm("coronoid_tip" + suf) - lm("condylion" + suf));
      add("mr", "mid-ramus", side, Part::Mandible, project_outward(mandible, target, lat, 20.0), false);
    }
    // mmb: the lower border of the mandible below the first molar: the lowest bone point of
    // this side within 2 mm of the molar's depth (z), moved onto the border along -Y.
    {
      std::optional<Vector3d> low;
      for (int v = 0; v < mandible.bone.num_vertices(); ++v) {
        const Vector3d q = mandible.bone.V.row(v).transpose();
        if (sx * (q.x() - x_mid) <= 0 || std::abs(q.z() - lm1.centre.z()) > 2.0) continue;
        if (!low || q.y() < low->y()) low = q;
      }
      SCULPTOR_CHECK(low.has_value(), InvalidArgument,
                     "ttable_bone_points: no {} mandible bone within 2 mm of the first molar's "
                     "depth z = {:.1f} (needed for mmb)", to_string(side), lm1.centre.z());
      add("mmb", "mid-mandibular border", side, Part::Mandible,
          project_outward(mandible, *low + 5.0 * up, -up, 10.0), false);
    }
  }
  return out;
}

std::vector<ThicknessMeasure> soft_tissue_thickness(const TriMesh& face,
                                                    const std::vector<BonePoint>& points) {
  SCULPTOR_CHECK(face.num_faces() > 0, InvalidArgument, "soft_tissue_thickness: the face mesh is empty");
  const TriangleBvh bvh(face.V, face.F);
  std::vector<ThicknessMeasure> out;
  for (const BonePoint& p : points) {
    ThicknessMeasure m;
    m.point = p;
    const auto closest = bvh.closest_point(p.position);
    m.closest_mm = closest.distance;
    const auto crossings = line_crossings(face, p.position, p.direction);
    const Crossing* ahead = nullptr;
    const Crossing* behind = nullptr;
    for (const auto& c : crossings) {
      if (c.t > 0.0 && !ahead) ahead = &c;
      if (c.t <= 0.0) behind = &c;
    }
    if (ahead && ahead->leaving) {
      m.along_normal_mm = ahead->t;
      m.hit = true;
      m.skin_point = p.position + ahead->t * p.direction;
    } else if (behind && behind->leaving) {  // the bone point is outside the skin
      m.along_normal_mm = behind->t;
      m.hit = true;
      m.skin_point = p.position + behind->t * p.direction;
    } else {
      m.along_normal_mm = closest.distance;
      m.skin_point = closest.point;
    }
    out.push_back(std::move(m));
  }
  return out;
}

std::vector<ThicknessMeasure> soft_tissue_thickness(const Subject& subject) {
  return soft_tissue_thickness(subject.face, ttable_bone_points(subject));
}

}  // namespace sculptor::anatomy
