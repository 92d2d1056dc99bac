// The characteristic face editor (applications.hpp; paper, "Skeleton driven characteristic face
// editor"): fit the model to a face scan, keep the personal skin offset (scan - fitted model face)
// in the frames of the model face's triangles, change gamma (and beta), add the offset back on
// the edited face. The edited scan keeps the scan's topology, frame and detail.
#include <spdlog/spdlog.h>

#include <cmath>

#include "sculptor/applications.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/surface_index.hpp"

namespace sculptor {
namespace {

// Orthonormal frame of triangle f (columns: edge 1, n x edge 1, n) and its point at bary.
Eigen::Matrix3d triangle_frame(const TriMesh& m, int f) {
  const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  const Eigen::Vector3d e1 = (b - a).normalized(), n = (b - a).cross(c - a).normalized();
  Eigen::Matrix3d frame;
  frame << e1, n.cross(e1), n;
  return frame;
}

Eigen::Vector3d triangle_point(const TriMesh& m, int f, const Eigen::Vector3d& bary) {
  return bary(0) * m.V.row(m.F(f, 0)).transpose() + bary(1) * m.V.row(m.F(f, 1)).transpose() +
         bary(2) * m.V.row(m.F(f, 2)).transpose();
}

void apply(const Coefficients& delta, Eigen::VectorXf& coeffs, const char* what) {
  for (const auto& [k, v] : delta) {
    SCULPTOR_CHECK(k >= 0 && k < coeffs.size(), InvalidArgument, "edit: {} component {} outside 0..{}", what, k,
                   coeffs.size() - 1);
    coeffs(k) += v;
  }
}

}  // namespace

PersonalOffset personal_offset(const TriMesh& model_face, const Eigen::MatrixX3d& points) {
  SCULPTOR_CHECK(model_face.F.rows() > 0, InvalidArgument, "personal_offset: the model face has no triangles");
  const SurfaceIndex index(model_face);
  PersonalOffset o;
  o.face.resize(points.rows());
  o.bary.resize(points.rows(), 3);
  o.offset.resize(points.rows(), 3);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const SurfacePoint sp = index.closest_point(points.row(i).transpose());
    o.face(i) = sp.face;
    o.bary.row(i) = sp.bary.transpose();
    const Eigen::Vector3d base = triangle_point(model_face, sp.face, sp.bary);
    o.offset.row(i) = (triangle_frame(model_face, sp.face).transpose() * (points.row(i).transpose() - base)).transpose();
  }
  return o;
}

Eigen::MatrixX3d apply_offset(const TriMesh& model_face, const PersonalOffset& o) {
  Eigen::MatrixX3d out(o.face.size(), 3);
  for (Eigen::Index i = 0; i < o.face.size(); ++i) {
    const int f = o.face(i);
    SCULPTOR_CHECK(f >= 0 && f < model_face.F.rows(), InvalidArgument,
                   "apply_offset: triangle {} outside the face's {} triangles", f, model_face.F.rows());
    out.row(i) = (triangle_point(model_face, f, o.bary.row(i).transpose()) +
                  triangle_frame(model_face, f) * o.offset.row(i).transpose())
                     .transpose();
  }
  return out;
}

FaceEdit edit_face(const SculptorModel& model, const TriMesh& face_scan, const Coefficients& trait_delta,
                   const Coefficients& shape_delta, const EditOptions& options) {
  const int fp = model.find_part("face");
  SCULPTOR_CHECK(fp >= 0, InvalidArgument, "edit: the model '{}' has no face part", model.name);
  SCULPTOR_CHECK(face_scan.num_vertices() > 0 && face_scan.F.rows() > 0, InvalidArgument,
                 "edit: the face scan is empty ({} vertices, {} triangles)", face_scan.num_vertices(),
                 face_scan.F.rows());
  Scan scan;
  scan.parts.emplace_back("face", face_scan);
  scan.source = "the face scan";
  HeadFitOptions fo = options.fit;
  fo.parts = {"face"};
  FaceEdit e;
  e.fit = fit(model, scan, fo);

  // The scan in the model frame (x_m = R (s x) + t); vertex fits take the scan as given.
  const Eigen::MatrixX3d x_model = scan_to_model(e.fit, face_scan.V);
  const TriMesh fitted = meshes(model, e.fit.params)[static_cast<std::size_t>(fp)];
  const PersonalOffset offset = personal_offset(fitted, x_model);
  e.reproduction_max_mm = (apply_offset(fitted, offset) - x_model).rowwise().squaredNorm().maxCoeff();
  e.reproduction_max_mm = std::sqrt(e.reproduction_max_mm) / e.fit.unit_scale;

  e.edited_params = e.fit.params;
  apply(trait_delta, e.edited_params.trait, "trait");
  apply(shape_delta, e.edited_params.shape, "shape");
  e.edited_head = meshes(model, e.edited_params);
  const Eigen::MatrixX3d moved = apply_offset(e.edited_head[static_cast<std::size_t>(fp)], offset);
  e.edited_scan = face_scan;
  e.edited_scan.V = model_to_scan(e.fit, moved);
  spdlog::info("edit: fitted by {} ({}); unedited round trip within {:.2g} mm; {} trait, {} shape components changed",
               e.fit.method, e.fit.placement, e.reproduction_max_mm, trait_delta.size(), shape_delta.size());
  return e;
}

nlohmann::json FaceEdit::report() const {
  return {{"fit", fit.report},
          {"reproduction_max_mm", reproduction_max_mm},
          {"trait", std::vector<float>(edited_params.trait.data(), edited_params.trait.data() + edited_params.trait.size())},
          {"shape", std::vector<float>(edited_params.shape.data(), edited_params.shape.data() + edited_params.shape.size())}};
}

}  // namespace sculptor
