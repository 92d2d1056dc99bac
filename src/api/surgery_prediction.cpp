// Surgery outcome prediction (applications.hpp): fit the patient, move the fitted bones by the plan
// (anatomy::apply_surgery's segments, on a Subject assembled from the fitted head and the model's
// landmarks), fit gamma to the planned bones with beta kept (the trait space is the space of
// post - pre offsets, paper eq. d_i = T_post - T_pre), and carry the scan's face by the change.
#include <spdlog/spdlog.h>

#include <cmath>

#include "sculptor/applications.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/model/fit.hpp"

namespace sculptor {
namespace {

// The model's vertex landmarks of a group as the anatomy module's (part, local vertex): the
// vertex with the largest barycentric weight.
std::vector<anatomy::VertexLandmark> vertex_landmarks(const SculptorModel& model, const std::string& group) {
  std::vector<anatomy::VertexLandmark> out;
  const LandmarkGroup* g = model.find_landmarks(group);
  if (!g) return out;
  for (Eigen::Index i = 0; i < g->vertices.rows(); ++i) {
    Eigen::Index c = 0;
    g->weights.row(i).maxCoeff(&c);
    const int v = g->vertices(i, c);
    for (const ModelPart& p : model.parts) {
      if (v < p.first_vertex || v >= p.first_vertex + p.num_vertices) continue;
      const anatomy::Part part = p.name == "mandible" ? anatomy::Part::Mandible
                                 : p.name == "maxilla" ? anatomy::Part::Maxilla
                                                       : anatomy::Part::Face;
      out.push_back({g->names[static_cast<std::size_t>(i)], part, v - p.first_vertex});
    }
  }
  return out;
}

const TriMesh& part_mesh(const SculptorModel& model, const std::vector<TriMesh>& parts, const std::string& name) {
  const int i = model.find_part(name);
  SCULPTOR_CHECK(i >= 0, InvalidArgument, "predict-surgery: the model '{}' has no {} part", model.name, name);
  return parts[static_cast<std::size_t>(i)];
}

}  // namespace

SurgeryPrediction predict_surgery(const SculptorModel& model, const Scan& patient, const anatomy::SurgeryPlan& plan,
                                  const SurgeryPredictionOptions& o) {
  SCULPTOR_CHECK(o.lambda_trait >= 0, InvalidArgument, "predict-surgery: lambda_trait {} must be >= 0", o.lambda_trait);
  SCULPTOR_CHECK(model.num_trait() > 0, InvalidArgument,
                 "predict-surgery: the model '{}' has no trait components (the space of surgical change)", model.name);
  const TriMesh* scan_face = patient.find("face");
  SCULPTOR_CHECK(scan_face, InvalidArgument, "predict-surgery: {} has no face mesh (the face is what is predicted)",
                 patient.source);
  SurgeryPrediction r;
  r.plan = plan;
  r.patient = fit(model, patient, o.fit);
  ModelParams& p0 = r.patient.params;

  anatomy::Subject pre;
  pre.mandible = part_mesh(model, r.patient.parts, "mandible");
  pre.maxilla = part_mesh(model, r.patient.parts, "maxilla");
  pre.face = part_mesh(model, r.patient.parts, "face");
  pre.skeletal = vertex_landmarks(model, "skeletal");
  pre.facial = vertex_landmarks(model, "facial");
  const anatomy::Subject planned = anatomy::apply_surgery(pre, plan);  // throws on impossible plans
  r.planned_mandible = planned.mandible;
  r.planned_maxilla = planned.maxilla;
  r.ratio_face = planned.face;

  // gamma = gamma_pre + gamma': the template shifted to the patient's (T + S beta + D gamma_pre) and
  // only the trait columns fitted to the planned bones; the prior |gamma'|^2 keeps the change small.
  SculptorModel shifted = model;
  {
    const Eigen::VectorXf offset = model.shapedirs * p0.shape + model.traitdirs * p0.trait;
    shifted.v_template += Eigen::Map<const VerticesF>(offset.data(), model.num_vertices(), 3);
    shifted.shapedirs.resize(shifted.shapedirs.rows(), 0);
  }
  FitOptions fo;
  fo.parts = {"mandible", "maxilla"};
  fo.lambda_trait = o.lambda_trait;
  Eigen::VectorXd y(3 * model.num_vertices());
  y.setZero();
  for (const auto& [name, mesh] : {std::pair<std::string, const TriMesh*>{"mandible", &planned.mandible},
                                   std::pair<std::string, const TriMesh*>{"maxilla", &planned.maxilla}}) {
    const ModelPart& mp = model.parts[static_cast<std::size_t>(model.find_part(name))];
    for (int v = 0; v < mp.num_vertices; ++v) y.segment<3>(3 * (mp.first_vertex + v)) = mesh->V.row(v).transpose();
  }
  const FitResult change = LinearFitter(shifted, fo).fit(y);
  r.predicted_params = p0;
  r.predicted_params.trait += change.trait.cast<float>();
  r.predicted_head = meshes(model, r.predicted_params);
  double sq = 0;
  int n = 0;
  for (const std::string name : {"mandible", "maxilla"}) {
    const TriMesh& a = part_mesh(model, r.predicted_head, name);
    const TriMesh& b = name == "mandible" ? planned.mandible : planned.maxilla;
    sq += (a.V - b.V).squaredNorm();
    n += static_cast<int>(a.V.rows());
  }
  r.planned_bone_rms_mm = std::sqrt(sq / n);

  // The scan's face over the fitted face, carried onto the predicted face (the face editor's offset).
  const Eigen::MatrixX3d x_model = scan_to_model(r.patient, scan_face->V);
  const PersonalOffset offset = personal_offset(part_mesh(model, r.patient.parts, "face"), x_model);
  const Eigen::MatrixX3d moved = apply_offset(part_mesh(model, r.predicted_head, "face"), offset);
  r.predicted_face = *scan_face;
  r.predicted_face.V = model_to_scan(r.patient, moved);
  spdlog::info("predict-surgery: {}: planned bones reached within {:.2f} mm RMS by the trait space", plan.name(),
               r.planned_bone_rms_mm);
  return r;
}

nlohmann::json SurgeryPrediction::report() const {
  return {{"plan", plan.to_json()},
          {"patient_fit", patient.report},
          {"planned_bone_rms_mm", planned_bone_rms_mm},
          {"trait", std::vector<float>(predicted_params.trait.data(),
                                       predicted_params.trait.data() + predicted_params.trait.size())}};
}

}  // namespace sculptor
