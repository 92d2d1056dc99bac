// Measurements from the geometry (never from the parameters) and the subject folder.
#include <fstream>

#include <nlohmann/json.hpp>

#include "anatomy/geometry.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/io/mesh_io.hpp"

namespace sculptor::anatomy {

using detail::Vector3d;

namespace {
Vector3d find(const Subject& s, const std::string& name) {
  for (const auto* list : {&s.skeletal, &s.facial})
    for (const auto& l : *list)
      if (l.name == name) return landmark_position(s, l);
  throw InvalidArgument(fmt::format("measure: subject has no landmark '{}'", name));
}
}  // namespace

Measurements measure(const Subject& s) {
  Measurements m;
  const Vector3d S = s.sella, N = s.nasion;
  const Vector3d A = find(s, "A_point"), B = find(s, "B_point"), me = find(s, "menton");
  m.sna_deg = detail::sagittal_angle_deg(S - N, A - N);
  m.snb_deg = detail::sagittal_angle_deg(S - N, B - N);
  // Signed: B ahead of A (counter-clockwise in the (z, y) plane) gives a negative ANB.
  const Eigen::Vector2d na(A.z() - N.z(), A.y() - N.y()), nb(B.z() - N.z(), B.y() - N.y());
  const double cross = na.x() * nb.y() - na.y() * nb.x();
  m.anb_deg = (cross < 0 ? 1.0 : -1.0) * detail::sagittal_angle_deg(A - N, B - N);
  const Vector3d col = find(s, "condylion_left"), cor = find(s, "condylion_right");
  const Vector3d gol = find(s, "gonion_left"), gor = find(s, "gonion_right");
  m.gonial_angle_left_deg = detail::sagittal_angle_deg(col - gol, me - gol);
  m.gonial_angle_right_deg = detail::sagittal_angle_deg(cor - gor, me - gor);
  m.gonial_angle_deg = 0.5 * (m.gonial_angle_left_deg + m.gonial_angle_right_deg);
  m.ramus_height_left_mm = (col - gol).norm();
  m.ramus_height_right_mm = (cor - gor).norm();
  m.ramus_height_mm = 0.5 * (m.ramus_height_left_mm + m.ramus_height_right_mm);
  m.bigonial_width_mm = (gol - gor).norm();
  m.bicondylar_width_mm = (col - cor).norm();
  m.mandibular_plane_deg = detail::sagittal_angle_deg(N - S, me - 0.5 * (gol + gor));
  const Vector3d ans = find(s, "ANS");
  m.lower_face_height_mm = (ans - me).norm();
  m.total_face_height_mm = (N - me).norm();
  const Vector3d ui = find(s, "upper_incisor_edge"), li = find(s, "lower_incisor_edge");
  // Clinical overjet: upper incisal edge to the labial surface of the lower central incisor
  // (the most anterior point of its crown, whose occlusal pole is the lower_incisor_edge vertex).
  double labial = li.z();
  for (const auto& l : s.skeletal) {
    if (l.name != "lower_incisor_edge") continue;
    if (!s.templates) {
      for (int v = l.vertex - detail::kCrownVertices + 1; v <= l.vertex; ++v)
        labial = std::max(labial, s.mandible.V(v, 2));
    } else {
      // Real crowns: the incisal part (within 10 mm of the edge) of the crown piece holding it.
      const std::vector<int> roots = vertex_component_roots(s.mandible.F, s.mandible.num_vertices());
      for (int v = 0; v < s.mandible.num_vertices(); ++v)
        if (roots[static_cast<size_t>(v)] == roots[static_cast<size_t>(l.vertex)] &&
            (s.mandible.V.row(v).transpose() - li).squaredNorm() < 100.0)
          labial = std::max(labial, s.mandible.V(v, 2));
    }
  }
  m.overjet_mm = ui.z() - labial;
  m.overbite_mm = li.y() - ui.y();
  m.chin_deviation_mm = me.x();
  m.skeletal_class = skeletal_class_of_anb(m.anb_deg);
  return m;
}

namespace {
nlohmann::json to_json(const AnatomyParams& p) {
  const SoftTissueThickness& t = p.soft_tissue;
  return {{"sna_deg", p.sna_deg},
          {"snb_deg", p.snb_deg},
          {"gonial_angle_deg", p.gonial_angle_deg},
          {"ramus_height_mm", p.ramus_height_mm},
          {"bigonial_width_mm", p.bigonial_width_mm},
          {"bicondylar_width_mm", p.bicondylar_width_mm},
          {"mandibular_plane_deg", p.mandibular_plane_deg},
          {"upper_face_height_mm", p.upper_face_height_mm},
          {"upper_incisor_height_mm", p.upper_incisor_height_mm},
          {"chin_prominence_mm", p.chin_prominence_mm},
          {"arch_width_mm", p.arch_width_mm},
          {"overjet_mm", p.overjet_mm},
          {"overbite_mm", p.overbite_mm},
          {"asymmetry_mm", p.asymmetry_mm},
          {"nose_projection_mm", p.nose_projection_mm},
          {"face_identity_seed", p.face_identity_seed},
          {"face_identity_sd", p.face_identity_sd},
          {"soft_tissue_mm",
           {{"glabella", t.glabella}, {"nasion", t.nasion}, {"mid_philtrum", t.mid_philtrum},
            {"labrale_superius", t.labrale_superius}, {"labrale_inferius", t.labrale_inferius},
            {"soft_b", t.soft_b}, {"pogonion", t.pogonion}, {"menton", t.menton},
            {"gonion", t.gonion}, {"zygion", t.zygion}, {"buccal", t.buccal}}}};
}
nlohmann::json to_json(const Measurements& m) {
  return {{"sna_deg", m.sna_deg},
          {"snb_deg", m.snb_deg},
          {"anb_deg", m.anb_deg},
          {"skeletal_class", to_string(m.skeletal_class)},
          {"gonial_angle_deg", m.gonial_angle_deg},
          {"gonial_angle_left_deg", m.gonial_angle_left_deg},
          {"gonial_angle_right_deg", m.gonial_angle_right_deg},
          {"ramus_height_mm", m.ramus_height_mm},
          {"ramus_height_left_mm", m.ramus_height_left_mm},
          {"ramus_height_right_mm", m.ramus_height_right_mm},
          {"mandible_width_bigonial_mm", m.bigonial_width_mm},
          {"bicondylar_width_mm", m.bicondylar_width_mm},
          {"mandibular_plane_deg", m.mandibular_plane_deg},
          {"lower_face_height_mm", m.lower_face_height_mm},
          {"total_face_height_mm", m.total_face_height_mm},
          {"overjet_mm", m.overjet_mm},
          {"overbite_mm", m.overbite_mm},
          {"chin_deviation_mm", m.chin_deviation_mm}};
}
void write_json(const std::filesystem::path& path, const nlohmann::json& j) {
  std::ofstream out(path);
  SCULPTOR_CHECK(out.good(), IoError, "{}: cannot open for writing", path.string());
  out << j.dump(2) << "\n";
  SCULPTOR_CHECK(out.good(), IoError, "{}: write failed", path.string());
}
}  // namespace

void write_subject(const std::filesystem::path& dir, const Subject& s) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create directory: {}", dir.string(), ec.message());
  io::write_mesh(dir / "mandible.ply", s.mandible);
  io::write_mesh(dir / "maxilla.ply", s.maxilla);
  io::write_mesh(dir / "face.ply", s.face);
  io::write_landmarks(dir / "landmarks.mrk.json", landmark_set(s));
  write_json(dir / "params.json", to_json(s.params));
  write_json(dir / "measurements.json", to_json(measure(s)));
  nlohmann::json ids;
  for (const auto* list : {&s.skeletal, &s.facial})
    for (const auto& l : *list) ids["landmarks"].push_back({{"name", l.name}, {"part", to_string(l.part)}, {"vertex", l.vertex}});
  ids["ibug68_face_vertices"] = std::vector<int>(s.ibug68.data(), s.ibug68.data() + s.ibug68.size());
  ids["condyle_left_mandible_vertices"] =
      std::vector<int>(s.condyle_left.data(), s.condyle_left.data() + s.condyle_left.size());
  ids["condyle_right_mandible_vertices"] =
      std::vector<int>(s.condyle_right.data(), s.condyle_right.data() + s.condyle_right.size());
  write_json(dir / "landmark_ids.json", ids);
}

}  // namespace sculptor::anatomy
