// The model's skull fitted to a CT's bone surfaces, and what it bounds (model_guide.hpp).
#include "sculptor/volume/model_guide.hpp"

#include <omp.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include <fmt/format.h>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sculptor::volume {

namespace {

const ModelPart& part_of(const SculptorModel& model, const std::string& name) {
  const int i = model.find_part(name);
  SCULPTOR_CHECK(i >= 0, InvalidArgument, "model guide: the model has no '{}' part", name);
  return model.parts[static_cast<std::size_t>(i)];
}

Eigen::MatrixX3d part_vertices(const SkullFit& fit, const ModelPart& part) {
  return fit.head.middleRows(part.first_vertex, part.num_vertices);
}

// Every vertex of a fit's head in the scan's (the CT's) frame: x_model = R x_ct + t, so
// x_ct = R^T (x_model - t), as rows (x_model - t)^T R.
Eigen::MatrixX3d in_scan_frame(const MeshFitResult& r) {
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> v(r.fit.vertices.data(),
                                                                                       r.fit.vertices.size() / 3, 3);
  return (v.rowwise() - r.translation.transpose()) * r.rotation;
}

// The vertices of the longest boundary loop (the outer edge of a face mask; eye and mouth
// openings are shorter loops).
std::vector<bool> outer_boundary_mask(const Eigen::MatrixX3d& V, const Eigen::MatrixX3i& F) {
  std::map<std::pair<int, int>, int> uses;
  for (int t = 0; t < F.rows(); ++t)
    for (int c = 0; c < 3; ++c) {
      const int a = F(t, c), b = F(t, (c + 1) % 3);
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  std::vector<std::vector<int>> next(static_cast<std::size_t>(V.rows()));
  for (const auto& [e, n] : uses)
    if (n == 1) {
      next[static_cast<std::size_t>(e.first)].push_back(e.second);
      next[static_cast<std::size_t>(e.second)].push_back(e.first);
    }
  // Loops as connected pieces of the boundary graph; the one with the largest length wins.
  std::vector<int> loop(static_cast<std::size_t>(V.rows()), -1);
  std::vector<double> length;
  for (int v = 0; v < V.rows(); ++v) {
    if (next[static_cast<std::size_t>(v)].empty() || loop[static_cast<std::size_t>(v)] >= 0) continue;
    const int id = static_cast<int>(length.size());
    length.push_back(0.0);
    std::vector<int> stack{v};
    loop[static_cast<std::size_t>(v)] = id;
    while (!stack.empty()) {
      const int a = stack.back();
      stack.pop_back();
      for (int b : next[static_cast<std::size_t>(a)]) {
        length[static_cast<std::size_t>(id)] += 0.5 * (V.row(a) - V.row(b)).norm();
        if (loop[static_cast<std::size_t>(b)] < 0) {
          loop[static_cast<std::size_t>(b)] = id;
          stack.push_back(b);
        }
      }
    }
  }
  std::vector<bool> mask(static_cast<std::size_t>(V.rows()), false);
  if (length.empty()) return mask;
  const auto outer = static_cast<int>(std::max_element(length.begin(), length.end()) - length.begin());
  for (int v = 0; v < V.rows(); ++v) mask[static_cast<std::size_t>(v)] = loop[static_cast<std::size_t>(v)] == outer;
  return mask;
}

}  // namespace

void ModelGuideOptions::validate() const {
  SCULPTOR_CHECK(maxilla_margin_mm >= 0 && placement_distance_mm > 0 && placement_rounds >= 1 && max_rounds >= 1 &&
                     tolerance_mm >= 0 && resplit_within_mm >= 0 && resplit_closer_mm >= 0 && max_rotation_deg > 0 &&
                     max_mandible_rms_mm > 0,
                 InvalidArgument,
                 "ModelGuideOptions: maxilla_margin_mm {} >= 0, placement_distance_mm {} > 0, placement_rounds {} "
                 "and max_rounds {} >= 1, tolerance_mm {} >= 0, resplit_within_mm {} and resplit_closer_mm {} >= 0, max_rotation_deg {} and max_mandible_rms_mm {} > 0",
                 maxilla_margin_mm, placement_distance_mm, placement_rounds, max_rounds, tolerance_mm, resplit_within_mm, resplit_closer_mm,
                 max_rotation_deg, max_mandible_rms_mm);
}

nlohmann::json SkullFit::to_json() const {
  nlohmann::json j = {{"fitted", fitted}};
  if (!reason.empty()) j["reason"] = reason;
  if (fit.rounds.empty()) return j;
  j["placement"] = {{"rounds", placement_rounds}, {"seconds", placement_seconds}, {"on_all_bone", placed_on_all_bone}};
  j["seconds"] = fit_seconds;
  j["rounds"] = fit.rounds.size();
  nlohmann::json rms = nlohmann::json::array();
  for (const MeshFitRound& r : fit.rounds) rms.push_back(std::round(r.rms_mm * 1000.0) / 1000.0);
  j["rms_mm_by_round"] = rms;
  j["converged"] = fit.converged;
  j["rotation_deg"] = Eigen::AngleAxisd(fit.rotation).angle() * 180.0 / M_PI;
  j["translation_mm"] = {fit.translation.x(), fit.translation.y(), fit.translation.z()};
  for (const MeshFitPart& p : fit.parts)
    j["parts"][p.name] = {{"model_to_scan_rms_mm", p.model_to_scan_rms_mm},
                          {"scan_to_model_rms_mm", p.scan_to_model_rms_mm},
                          {"matched", p.matched},
                          {"vertices", p.vertices}};
  return j;
}

SkullFit fit_skull(const SculptorModel& model, const TriMesh& mandible, const TriMesh& maxilla,
                   const ModelGuideOptions& o) {
  o.validate();
  SkullFit out;
  if (mandible.num_faces() == 0) {
    out.reason = "no mandible surface to fit";
    return out;
  }
  const ModelPart& pm = part_of(model, "mandible");
  part_of(model, "maxilla");
  // The union of the bone surfaces (both jaws' targets in stage 2).
  TriMesh bone;
  bone.V = mandible.V;
  bone.F = mandible.F;
  if (maxilla.num_faces() > 0) {
    bone.V.conservativeResize(mandible.V.rows() + maxilla.V.rows(), 3);
    bone.V.bottomRows(maxilla.V.rows()) = maxilla.V;
    bone.F.conservativeResize(mandible.F.rows() + maxilla.F.rows(), 3);
    bone.F.bottomRows(maxilla.F.rows()) = maxilla.F.array() + static_cast<int>(mandible.V.rows());
  }
  // Stage 1, placement: the mandible's centroid onto the model's, then the mandible alone (the
  // scan's maxilla may carry the cranium and the spine) with a few shape components and a wide
  // radius, one-sided (model -> scan). When the split gave no mandible worth the name (less than a
  // third of the model mandible's area: the chin seed missed, the jaws stayed one piece) or the
  // mandible alone cannot be placed, both model jaws are placed on all the bone instead, and the
  // re-split by the fitted jaws (model_cut.cpp) recovers the mandible.
  const Eigen::Vector3d model_centre =
      model.v_template.middleRows(pm.first_vertex, pm.num_vertices).cast<double>().colwise().mean().transpose();
  FitOptions coarse;
  coarse.num_shape = std::min(5, model.num_shape());
  coarse.num_trait = model.num_shape() > 0 ? 0 : std::min(5, model.num_trait());
  MeshFitOptions place;
  place.max_distance_mm = o.placement_distance_mm;
  place.max_rounds = o.placement_rounds;
  place.scan_to_model_weight = 0.0;
  place.tolerance_mm = 0.05;
  place.initial_translation = model_centre - mandible.V.colwise().mean().transpose();
  const auto t0 = std::chrono::steady_clock::now();
  const double model_area =
      face_areas(model.v_template.middleRows(pm.first_vertex, pm.num_vertices).cast<double>(), pm.faces).sum();
  const bool small = face_areas(mandible.V, mandible.F).sum() < model_area / 3.0;
  // A fit that loses the bone (no vertex within reach: a placement gone astray) is a refusal,
  // not an error of the segmentation.
  MeshFitResult first;
  bool placed = false;
  if (!small) {
    try {
      first = fit_to_surfaces(model, {{"mandible", mandible.V, mandible.F}}, coarse, {}, place);
      placed = true;
    } catch (const NumericalError&) {
    }
  }
  if (!placed) {
    const ModelPart& px = part_of(model, "maxilla");
    Eigen::Vector3d skull_centre = Eigen::Vector3d::Zero();
    for (const ModelPart* p : {&pm, &px})
      skull_centre += model.v_template.middleRows(p->first_vertex, p->num_vertices).cast<double>().colwise().sum().transpose();
    skull_centre /= static_cast<double>(pm.num_vertices + px.num_vertices);
    place.initial_translation = skull_centre - bone.V.colwise().mean().transpose();
    out.placed_on_all_bone = true;
    try {
      first = fit_to_surfaces(model, {{"mandible", bone.V, bone.F}, {"maxilla", bone.V, bone.F}}, coarse, {}, place);
    } catch (const NumericalError& e) {
      out.reason = fmt::format("the model's skull could not be placed on the bone ({})", e.what());
      return out;
    }
  }
  const auto t1 = std::chrono::steady_clock::now();
  out.placement_rounds = static_cast<int>(first.rounds.size());
  out.placement_seconds = std::chrono::duration<double>(t1 - t0).count();
  // Stage 2: every component, the paper's priors, the default radius and trimming; the bone's
  // surface near the placed skull only (the cranium's vault and the spine have no model vertex).
  {
    const Eigen::MatrixX3d placed = in_scan_frame(first);
    const ModelPart& px = part_of(model, "maxilla");
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (const ModelPart* p : {&pm, &px}) {
      lo = lo.cwiseMin(placed.middleRows(p->first_vertex, p->num_vertices).colwise().minCoeff().transpose());
      hi = hi.cwiseMax(placed.middleRows(p->first_vertex, p->num_vertices).colwise().maxCoeff().transpose());
    }
    lo.array() -= 15.0;
    hi.array() += 15.0;
    std::vector<int> near;
    for (int t = 0; t < bone.F.rows(); ++t) {
      const Eigen::Vector3d x = bone.V.row(bone.F(t, 0)).transpose();
      if ((x.array() >= lo.array()).all() && (x.array() <= hi.array()).all()) near.push_back(t);
    }
    bone = submesh(bone, near);
  }
  MeshFitOptions fine;
  fine.max_rounds = o.max_rounds;
  fine.tolerance_mm = o.tolerance_mm;
  fine.scan_to_model_weight = 0.0;  // one-sided here too: the maxilla's scan carries the cranium
  fine.initial_rotation = first.rotation;
  fine.initial_translation = first.translation;
  try {
    SCULPTOR_CHECK(bone.num_faces() > 0, NumericalError, "no bone near the placed skull");
    out.fit = fit_to_surfaces(model, {{"mandible", bone.V, bone.F}, {"maxilla", bone.V, bone.F}}, FitOptions{}, {}, fine);
  } catch (const NumericalError& e) {
    out.reason = fmt::format("the model's skull could not be fitted to the bone ({})", e.what());
    return out;
  }
  out.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  out.head = in_scan_frame(out.fit);
  const double angle = Eigen::AngleAxisd(out.fit.rotation).angle() * 180.0 / M_PI;
  const double rms = out.fit.parts.front().model_to_scan_rms_mm;
  out.fitted = angle <= o.max_rotation_deg && rms <= o.max_mandible_rms_mm;
  if (!out.fitted)
    out.reason = fmt::format("the model's skull does not fit the bone (turned {:.0f} degrees, limit {:.0f}; mandible RMS "
                             "{:.2f} mm, limit {:.2f})",
                             angle, o.max_rotation_deg, rms, o.max_mandible_rms_mm);
  return out;
}

io::LandmarkSet place_landmarks(const SculptorModel& model, const SkullFit& fit,
                                const std::vector<std::pair<std::string, const TriMesh*>>& surfaces) {
  SCULPTOR_CHECK(fit.fitted, InvalidArgument, "place_landmarks: the skull was not fitted ({})", fit.reason);
  const LandmarkGroup* group = model.find_landmarks("skeletal");
  SCULPTOR_CHECK(group != nullptr, InvalidArgument, "place_landmarks: the model has no 'skeletal' landmarks");
  std::vector<std::unique_ptr<TriangleBvh>> bvh(model.parts.size());
  for (const auto& [name, mesh] : surfaces) {
    const int i = model.find_part(name);
    if (i >= 0 && mesh != nullptr && mesh->num_faces() > 0)
      bvh[static_cast<std::size_t>(i)] = std::make_unique<TriangleBvh>(mesh->V, mesh->F);
  }
  io::LandmarkSet out;
  out.names = group->names;
  out.points.resize(static_cast<Eigen::Index>(group->names.size()), 3);
  for (Eigen::Index l = 0; l < out.points.rows(); ++l) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c) x += group->weights(l, c) * fit.head.row(group->vertices(l, c)).transpose();
    int part = -1;
    for (std::size_t i = 0; i < model.parts.size(); ++i) {
      const ModelPart& p = model.parts[i];
      if (group->vertices(l, 0) >= p.first_vertex && group->vertices(l, 0) < p.first_vertex + p.num_vertices)
        part = static_cast<int>(i);
    }
    if (part >= 0 && bvh[static_cast<std::size_t>(part)]) x = bvh[static_cast<std::size_t>(part)]->closest_point(x).point;
    out.points.row(l) = x.transpose();
  }
  return out;
}

PartDistance::PartDistance(const SculptorModel& model, const SkullFit& fit, const std::string& part, double cap_mm,
                           double step_mm, bool deep_inside, const Eigen::AlignedBox3d& clip)
    : step_(step_mm), cap_(cap_mm) {
  SCULPTOR_CHECK(fit.fitted, InvalidArgument, "PartDistance: the skull was not fitted ({})", fit.reason);
  SCULPTOR_CHECK(step_mm > 0 && cap_mm > 0, InvalidArgument, "PartDistance: step {} and cap {} must be > 0", step_mm,
                 cap_mm);
  const ModelPart& p = part_of(model, part);
  const Eigen::MatrixX3d v = part_vertices(fit, p);
  const TriangleBvh bvh(v, p.faces);
  const Eigen::MatrixX3d fn = per_face_normals(v, p.faces);
  const double pad = cap_mm + step_mm;
  lo_ = (v.colwise().minCoeff().transpose().array() - pad).max(clip.min().array());
  const Eigen::Vector3d hi = (v.colwise().maxCoeff().transpose().array() + pad).min(clip.max().array());
  n_ = (((hi - lo_) / step_mm).array().ceil().cast<int>() + 1).max(1);
  value_.assign(static_cast<std::size_t>(n_.prod()), 0.0f);
#pragma omp parallel for collapse(2) schedule(dynamic, 4)
  for (int k = 0; k < n_.z(); ++k)
    for (int j = 0; j < n_.y(); ++j)
      for (int i = 0; i < n_.x(); ++i) {
        const Eigen::Vector3d x = lo_ + step_mm * Eigen::Vector3d(i, j, k);
        const TriangleBvh::Closest c = bvh.closest_point(x, cap_mm);
        double d = 0;
        if (c.face < 0) d = deep_inside && bvh.inside(x) ? -cap_mm : cap_mm;
        else d = (x - c.point).dot(fn.row(c.face).transpose()) < 0 ? -c.distance : c.distance;
        value_[(static_cast<std::size_t>(k) * n_.y() + j) * n_.x() + i] = static_cast<float>(d);
      }
}

double PartDistance::operator()(const Eigen::Vector3d& x) const {
  const Eigen::Vector3d u = (x - lo_) / step_;
  if ((u.array() < 0).any() || (u.array() >= (n_.cast<double>().array() - 1)).any()) return cap_;
  const Eigen::Vector3i c = u.cast<int>();
  const Eigen::Vector3d f = u - c.cast<double>();
  double d = 0;
  for (int corner = 0; corner < 8; ++corner) {
    const int di = corner & 1, dj = (corner >> 1) & 1, dk = corner >> 2;
    const double w = (di ? f.x() : 1 - f.x()) * (dj ? f.y() : 1 - f.y()) * (dk ? f.z() : 1 - f.z());
    d += w * value_[(static_cast<std::size_t>(c.z() + dk) * n_.y() + (c.y() + dj)) * n_.x() + (c.x() + di)];
  }
  return d;
}

TriMesh crop_to_model_face(const TriMesh& skin, const SculptorModel& model, const SkullFit& fit,
                           double max_distance_mm) {
  SCULPTOR_CHECK(fit.fitted, InvalidArgument, "crop_to_model_face: the skull was not fitted ({})", fit.reason);
  const ModelPart& pf = part_of(model, "face");
  // The face predicted from the bone can sit a centimetre off the skin of a head the model does
  // not know; the model face is fitted to the skin first (from the skull's placement, the leading
  // shape components, one-sided: the skin covers the whole head).
  FitOptions fo;
  fo.parts = {"face"};
  fo.num_shape = std::min(10, model.num_shape());
  fo.num_trait = model.num_shape() > 0 ? 0 : std::min(5, model.num_trait());
  MeshFitOptions mo;
  mo.initial_rotation = fit.fit.rotation;
  mo.initial_translation = fit.fit.translation;
  mo.max_rounds = 15;
  mo.tolerance_mm = 0.01;
  mo.max_distance_mm = 15.0;
  mo.scan_to_model_weight = 0.0;
  const MeshFitResult face_fit = fit_to_surfaces(model, {{"face", skin.V, skin.F}}, fo, {}, mo);
  const Eigen::MatrixX3d fv = in_scan_frame(face_fit).middleRows(pf.first_vertex, pf.num_vertices);
  const TriangleBvh bvh(fv, pf.faces);
  // A triangle with a vertex on the face's outer boundary is at its edge: skin beyond the model's
  // face projects onto that boundary, i.e. onto such a triangle.
  const std::vector<bool> on_boundary = outer_boundary_mask(fv, pf.faces);
  std::vector<char> keep(static_cast<std::size_t>(skin.num_vertices()), 0);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < skin.num_vertices(); ++v) {
    const TriangleBvh::Closest c = bvh.closest_point(skin.V.row(v).transpose(), max_distance_mm);
    bool inner = c.face >= 0;
    for (int k = 0; inner && k < 3; ++k) inner = !on_boundary[static_cast<std::size_t>(pf.faces(c.face, k))];
    keep[static_cast<std::size_t>(v)] = inner;
  }
  std::vector<int> faces;
  for (int t = 0; t < skin.num_faces(); ++t)
    if (keep[static_cast<std::size_t>(skin.F(t, 0))] && keep[static_cast<std::size_t>(skin.F(t, 1))] &&
        keep[static_cast<std::size_t>(skin.F(t, 2))])
      faces.push_back(t);
  const TriMesh kept = submesh(skin, faces);
  return submesh(kept, largest_face_component(kept.F, kept.num_vertices()));
}

}  // namespace sculptor::volume
