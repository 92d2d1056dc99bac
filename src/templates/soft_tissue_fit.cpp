// Step B of the real templates (docs/plans/real-templates.md): the ICT face fitted over the
// placed bones so that the soft-tissue thickness at the T-Table landmarks is the 2023 T-Table's
// pooled mean, and the skull lies inside the face everywhere.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <map>

#include "sculptor/anatomy/soft_tissue.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/rbf_warp.hpp"
#include "sculptor/core/self_intersection.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace sculptor::templates {
namespace {

Eigen::Index nearest_vertex(const Eigen::MatrixX3d& V, const Eigen::Vector3d& p) {
  Eigen::Index best = 0;
  (V.rowwise() - p.transpose()).rowwise().squaredNorm().minCoeff(&best);
  return best;
}

void move_face(anatomy::FaceTemplate& f, const Eigen::MatrixX3d& offset) { f.mesh.V += offset; }

}  // namespace

SoftTissueFitReport fit_face_over_bones(anatomy::RealTemplates& t, const std::vector<anatomy::ThicknessNorm>& norms,
                                        const SoftTissueFitOptions& o) {
  std::map<std::string, const anatomy::ThicknessNorm*> table;
  for (const auto& n : norms)
    if (n.source == "T23" && !n.code.empty()) table[n.code] = &n;
  SCULPTOR_CHECK(!table.empty(), InvalidArgument, "fit_face_over_bones: no T23 rows in the norms");
  const Eigen::Index M = static_cast<Eigen::Index>(t.face.identity.size()), nv = t.face.mesh.V.rows();
  const int K = 7;  // small rotation (3), translation (3), scale (1) about the face's centroid
  Eigen::VectorXd w_total = Eigen::VectorXd::Zero(M);
  SoftTissueFitReport report;
  for (int round = 0; round < o.rounds; ++round) {
    const anatomy::Subject s = anatomy::subject_of(t);
    const std::vector<anatomy::ThicknessMeasure> meas = anatomy::soft_tissue_thickness(s);
    const Eigen::Vector3d c = t.face.mesh.V.colwise().mean().transpose();
    std::vector<Eigen::RowVectorXd> rows;
    std::vector<double> rhs;
    for (const auto& m : meas) {
      const auto it = table.find(m.point.code);
      // A line that runs through a nostril or the mouth to the far side of the closed head is no
      // depth: beyond max_depth_mm (measured: the deepest T-Table mean is 26 mm) it is left out.
      if (it == table.end() || !m.hit || m.along_normal_mm > o.max_depth_mm) continue;
      // Huber weights: a point far off (the ICT face is another person than the dynjaw skull)
      // pulls linearly, not quadratically.
      const double z = std::abs(it->second->mean_mm - m.along_normal_mm) / it->second->sd_mm;
      const double wk = (z <= 2.0 ? 1.0 : std::sqrt(2.0 / z)) / it->second->sd_mm;
      const Eigen::Index v = nearest_vertex(t.face.mesh.V, m.skin_point);
      const Eigen::Vector3d n = m.point.direction, p = t.face.mesh.V.row(v).transpose() - c;
      Eigen::RowVectorXd r(K + M);
      r.segment<3>(0) = wk * p.cross(n).transpose();  // d(n . (theta x p)) / d theta
      r.segment<3>(3) = wk * n.transpose();
      r(6) = wk * n.dot(p);
      for (Eigen::Index j = 0; j < M; ++j) r(K + j) = wk * n.dot(t.face.identity[static_cast<size_t>(j)].row(v).transpose());
      rows.push_back(r);
      rhs.push_back(wk * (it->second->mean_mm - m.along_normal_mm));
      if (round == 0) spdlog::debug("  {} {:.1f} (T23 {:.1f})", m.point.label(), m.along_normal_mm, it->second->mean_mm);
    }
    SCULPTOR_CHECK(rows.size() >= 8, InvalidArgument, "fit_face_over_bones: only {} T-Table points reach the skin",
                   rows.size());
    Eigen::MatrixXd A(static_cast<Eigen::Index>(rows.size()), K + M);
    Eigen::VectorXd b(A.rows());
    for (size_t k = 0; k < rows.size(); ++k) {
      A.row(static_cast<Eigen::Index>(k)) = rows[k];
      b(static_cast<Eigen::Index>(k)) = rhs[k];
    }
    // Ridge: the identity weights towards 0 in sd units (a prior N(0, 1/lambda)), the pose a little.
    Eigen::MatrixXd H = A.transpose() * A;
    Eigen::VectorXd g = A.transpose() * b;
    // Pose: a few degrees, a few percent of scale, translation free (a small ridge).
    H.diagonal().segment<3>(0).array() += o.pose_ridge * 3000.0;  // ~1 per (1 deg)^2
    H.diagonal().segment<3>(3).array() += o.pose_ridge * 0.01;
    H(6, 6) += o.pose_ridge * 2500.0;                                 // ~1 per (2 %)^2
    H.diagonal().tail(M).array() += o.identity_ridge;
    g.tail(M) -= o.identity_ridge * w_total;  // the prior is on the accumulated weights
    const Eigen::VectorXd x = H.ldlt().solve(g);
    spdlog::debug("soft-tissue fit round {}: {} points, residual {:.3f}, rotation {:.3g} translation {:.3g} scale {:.3g} w {:.3g}", round, rows.size(), b.norm(), x.segment<3>(0).norm(), x.segment<3>(3).norm(), x(6), x.tail(M).norm());
    const Eigen::Vector3d theta = x.segment<3>(0), dt = x.segment<3>(3);
    Eigen::MatrixX3d off(nv, 3);
    for (Eigen::Index v = 0; v < nv; ++v) {
      const Eigen::Vector3d p = t.face.mesh.V.row(v).transpose() - c;
      off.row(v) = (theta.cross(p) + dt + x(6) * p).transpose();
    }
    for (Eigen::Index j = 0; j < M; ++j) off += x(K + j) * t.face.identity[static_cast<size_t>(j)];
    move_face(t.face, off);
    w_total += x.tail(M);
    report.scale *= 1.0 + x(6);
    SCULPTOR_CHECK(t.face.mesh.V.allFinite(), InvalidArgument, "fit_face_over_bones: round {} diverged", round);
  }
  report.identity_weights = w_total;
  // Bone outside the skin: the skin pushed out over it (anatomy/templates.hpp), crossings pulled apart.
  anatomy::SkinPushOptions po;
  po.clearance_mm = o.clearance_mm;
  po.sigma_mm = o.push_radius_mm;
  po.probe_mm = 1e9;  // the face was only fitted at the T-Table points: test every bone vertex
  report.bone_vertices_pushed = anatomy::push_skin_over_bones(t.face.mesh, {&t.mandible.mesh, &t.maxilla.mesh}, po);
  const SeparationReport sep = separate_self_intersections(t.face.mesh);
  report.crossings_separated = sep.pairs_first;
  report.crossings_left = sep.pairs_left;
  const std::vector<anatomy::ThicknessMeasure> meas = anatomy::soft_tissue_thickness(anatomy::subject_of(t));
  for (const auto& m : meas) {
    const auto it = table.find(m.point.code);
    if (it == table.end()) continue;
    report.points.push_back({m.point.label(), m.along_normal_mm, it->second->mean_mm, it->second->sd_mm, m.hit});
    if (m.hit && std::abs(m.along_normal_mm - it->second->mean_mm) <= it->second->sd_mm) ++report.within_one_sd;
  }
  spdlog::info("real templates: face fitted over the bones: {} of {} T-Table points within 1 SD, scale {:.3f}, "
               "|w| {:.2f}, {} bone-vertex pushes, {} crossings separated ({} left)",
               report.within_one_sd, report.points.size(), report.scale, w_total.norm(), report.bone_vertices_pushed,
               report.crossings_separated, report.crossings_left);
  return report;
}

}  // namespace sculptor::templates
