// The real templates together: bones placed in the model frame, the face fitted over them.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <map>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rbf_warp.hpp"
#include "sculptor/core/rigid.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace sculptor::templates {
namespace {

using anatomy::VertexLandmark;

std::map<std::string, Eigen::Vector3d> positions(const TriMesh& m, const std::vector<VertexLandmark>& ls) {
  std::map<std::string, Eigen::Vector3d> out;
  for (const auto& l : ls) out[l.name] = m.V.row(l.vertex).transpose();
  return out;
}

// The procedural mean subject (AnatomyParams{}, coarse): the frame conventions (FH at y = 0,
// nasion (0, 27, 0), the condyles in the fossae) the real templates are placed in.
const anatomy::Subject& procedural_mean() {
  static const anatomy::Subject s = [] {
    anatomy::AnatomyOptions o;
    o.resolution = anatomy::AnatomyResolution::coarse();
    return anatomy::generate_subject(anatomy::AnatomyParams{}, o);
  }();
  return s;
}

// Rigid map of `from` named points onto the same names of `to`.
SimilarityTransform fit_names(const std::map<std::string, Eigen::Vector3d>& from,
                              const std::map<std::string, Eigen::Vector3d>& to, bool with_scale, double* rms) {
  std::vector<Eigen::Vector3d> a, b;
  for (const auto& [name, p] : from)
    if (const auto it = to.find(name); it != to.end()) {
      a.push_back(p);
      b.push_back(it->second);
    }
  SCULPTOR_CHECK(a.size() >= 4, InvalidArgument, "real templates: only {} landmarks shared with the procedural subject",
                 a.size());
  Eigen::MatrixX3d A(static_cast<Eigen::Index>(a.size()), 3), B(A.rows(), 3);
  for (size_t i = 0; i < a.size(); ++i) {
    A.row(static_cast<Eigen::Index>(i)) = a[i].transpose();
    B.row(static_cast<Eigen::Index>(i)) = b[i].transpose();
  }
  ProcrustesOptions po;
  po.with_scale = with_scale;
  const SimilarityTransform T = procrustes(A, B, {}, po);
  if (rms) *rms = std::sqrt((T.apply(A) - B).rowwise().squaredNorm().mean());
  return T;
}

void apply(const SimilarityTransform& T, TriMesh& m) { m.V = T.apply(m.V); }

}  // namespace

void place_bones(anatomy::RealTemplates& t) {
  const anatomy::Subject& mean = procedural_mean();
  // The maxilla carries the frame (FH through orbitale, the midline, the incisors); the mandible
  // comes along as the CT put it (the bite closed). The infraorbital foramina are approximate.
  auto from = positions(t.maxilla.mesh, t.maxilla.skeletal);
  for (const char* n : {"infraorbital_foramen_left", "infraorbital_foramen_right"}) from.erase(n);
  const auto to = positions(mean.maxilla, mean.skeletal);
  double rms = 0;
  const SimilarityTransform T = fit_names(from, to, false, &rms);
  apply(T, t.mandible.mesh);
  apply(T, t.maxilla.mesh);
  spdlog::info("real templates: bones placed on the procedural mean's {} maxilla landmarks, RMS {:.2f} mm", from.size(),
               rms);
}

void conform_bones(anatomy::RealTemplates& t) {
  const anatomy::Subject& mean = procedural_mean();
  const auto to = positions(mean.mandible, mean.skeletal);
  const auto to_maxilla = positions(mean.maxilla, mean.skeletal);
  for (anatomy::BoneTemplate* b : {&t.mandible, &t.maxilla}) {
    const auto& target = b == &t.mandible ? to : to_maxilla;
    const auto from = positions(b->mesh, b->skeletal);
    Eigen::MatrixX3d c(static_cast<Eigen::Index>(from.size()), 3), d(c.rows(), 3);
    Eigen::Index k = 0;
    for (const auto& [name, p] : from) {
      const auto it = target.find(name);
      SCULPTOR_CHECK(it != target.end(), InvalidArgument, "real templates: landmark '{}' has no procedural twin", name);
      c.row(k) = p.transpose();
      d.row(k++) = (it->second - p).transpose();
    }
    RbfWarpOptions o;
    o.ridge = 1e-3;
    const RbfWarp w = fit_rbf_warp(c, d, o);
    const double moved = std::sqrt(d.rowwise().squaredNorm().mean());
    b->mesh.V += w.displacements(b->mesh.V);
    spdlog::info("real templates: {} conformed to the procedural mean's {} landmarks (they moved {:.2f} mm RMS)",
                 b == &t.mandible ? "mandible" : "maxilla", from.size(), moved);
  }
}

void place_face(anatomy::RealTemplates& t) {
  const anatomy::Subject& mean = procedural_mean();
  double rms = 0;
  const SimilarityTransform T =
      fit_names(positions(t.face.mesh, t.face.facial), positions(mean.face, mean.facial), true, &rms);
  apply(T, t.face.mesh);
  const Eigen::Matrix3d L = T.s * T.R;  // offsets turn and scale with the mesh
  for (auto* modes : {&t.face.identity, &t.face.expressions})
    for (Eigen::MatrixX3d& d : *modes) d = d * L.transpose();
  spdlog::info("real templates: face placed on the procedural mean's facial landmarks, scale {:.3f}, RMS {:.2f} mm",
               T.s, rms);
}

anatomy::RealTemplates build_real_templates(const std::filesystem::path& root, const RealTemplateOptions& options) {
  const std::filesystem::path ict = root / "ict-facekit", dynjaw = root / "skull" / "artisynth" / "dynjaw";
  anatomy::RealTemplates t;
  t.face = build_face_template(ict, options.face);
  t.mandible = build_mandible_template(dynjaw, options.bones);
  t.maxilla = build_maxilla_template(dynjaw, options.bones);
  place_bones(t);
  conform_bones(t);
  place_face(t);
  const std::filesystem::path norms = root / "anatomy" / "soft_tissue_thickness.csv";
  if (std::filesystem::exists(norms))
    fit_face_over_bones(t, anatomy::read_thickness_norms(norms), options.soft_tissue);
  else
    spdlog::warn("real templates: {} not found: the face is placed by its landmarks only", norms.string());
  const std::string ict_licence = "MIT (ICT-FaceKit, ict-facekit/LICENSE: keep its copyright notice)";
  const std::string artisynth_licence =
      "BSD-3 with citation clause (ArtiSynth, skull/artisynth/LICENSE: keep its copyright notice)";
  for (const char* f : {"ict-facekit/generic_neutral_mesh.obj", "ict-facekit/ict_facekit_shapes.npz",
                        "ict-facekit/vertex_indices.json"})
    t.sources.push_back({f, sha256_of_file(root / f), ict_licence});
  for (const char* f : {"skull/artisynth/dynjaw/jaw.obj", "skull/artisynth/dynjaw/maxilla.obj"})
    t.sources.push_back({f, sha256_of_file(root / f), artisynth_licence});
  if (std::filesystem::exists(norms))
    t.sources.push_back({"anatomy/soft_tissue_thickness.csv", sha256_of_file(norms),
                         "CC BY 4.0 (2023 T-Table, Hona & Stephan 2024; anatomy/SOURCES.md)"});
  return t;
}

}  // namespace sculptor::templates
