// Lipo-level change (applications.hpp; paper, "Face Generation with Lipo Level Change Effect"):
//   the skull of the fit with the minimum error is the person's (an adult skull does not change
//   with body weight); the lipo map omega_i = 1/N sum_j min_u |v_ij - u|^2 over the skull,
//   max-normalised; E_lipo = omega |G - T_f| + (1 - omega) |G - T^_f| per vertex (squared), whose
//   minimiser is G_j = T^_f + omega (T_f^j - T^_f) (the paper's optimisation of B and delta has
//   this closed form per vertex); a PCA of G_j - T^_f gives the puffiness components and delta.
#include <spdlog/spdlog.h>

#include <cmath>

#include "sculptor/applications.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/pca.hpp"
#include "sculptor/core/surface_index.hpp"

namespace sculptor {
namespace {

Eigen::VectorXd flat(const TriMesh& m) {
  Eigen::VectorXd v(3 * m.V.rows());
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) v.segment<3>(3 * i) = m.V.row(i).transpose();
  return v;
}

}  // namespace

LipoModel learn_lipo(const SculptorModel& model, const std::vector<Scan>& scans, const LipoOptions& o) {
  SCULPTOR_CHECK(scans.size() >= 2, InvalidArgument,
                 "lipo: {} scan(s) given; the lipo change needs the same person at two or more levels", scans.size());
  SCULPTOR_CHECK(o.num_components >= 1, InvalidArgument, "lipo: num_components {} must be >= 1", o.num_components);
  SCULPTOR_CHECK(o.clearance_mm >= 0, InvalidArgument, "lipo: clearance_mm {} must be >= 0", o.clearance_mm);
  const int fp = model.find_part("face"), mdb = model.find_part("mandible"), mxl = model.find_part("maxilla");
  SCULPTOR_CHECK(fp >= 0 && mdb >= 0 && mxl >= 0, InvalidArgument,
                 "lipo: the model '{}' needs mandible, maxilla and face parts", model.name);
  const ModelPart& face_part = model.parts[static_cast<std::size_t>(fp)];
  LipoModel l;
  l.clearance_mm = o.clearance_mm;
  l.map = o.map;
  HeadFitOptions fo = o.fit;
  fo.parts = {"face"};
  for (const Scan& s : scans) {
    const TriMesh* face = s.find("face");
    SCULPTOR_CHECK(face, InvalidArgument, "lipo: {} has no face mesh", s.source);
    Scan only_face;
    only_face.source = s.source;
    only_face.parts.emplace_back("face", *face);
    l.fits.push_back(fit(model, only_face, fo));
    l.fit_rms_mm.push_back(part_rms_mm(l.fits.back(), "face"));
    // In the model's face topology the scan itself (its detail), else the fitted face.
    if (face->num_vertices() == face_part.num_vertices && l.fits.back().method == "vertex") {
      l.faces.push_back(*face);
    } else {
      l.faces.push_back(l.fits.back().parts[static_cast<std::size_t>(fp)]);
    }
  }
  for (std::size_t j = 1; j < l.fit_rms_mm.size(); ++j)
    if (l.fit_rms_mm[j] < l.fit_rms_mm[static_cast<std::size_t>(l.skull_scan)]) l.skull_scan = static_cast<int>(j);
  const HeadFit& best = l.fits[static_cast<std::size_t>(l.skull_scan)];
  l.skull = concatenate(std::vector<const TriMesh*>{&best.parts[static_cast<std::size_t>(mdb)],
                                                    &best.parts[static_cast<std::size_t>(mxl)]});
  l.neutral_face = l.faces[static_cast<std::size_t>(l.skull_scan)];
  l.skull_index = std::make_shared<const SurfaceIndex>(l.skull);

  const Eigen::Index nv = l.neutral_face.V.rows();
  const double n_faces = static_cast<double>(l.faces.size());
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(nv), sum_sq = Eigen::VectorXd::Zero(nv);
  for (const TriMesh& f : l.faces)
    for (Eigen::Index i = 0; i < nv; ++i) {
      const double d = l.skull_index->closest_point(f.V.row(i).transpose()).distance;
      sum(i) += d;
      sum_sq(i) += d * d;
    }
  l.lipo_map = o.map == LipoMap::Depth ? Eigen::VectorXd(sum_sq / n_faces)
                                       : Eigen::VectorXd((sum_sq / n_faces - (sum / n_faces).cwiseAbs2()).cwiseMax(0.0));
  SCULPTOR_CHECK(l.lipo_map.maxCoeff() > 0, NumericalError, "lipo: every face vertex lies on the skull");
  l.lipo_map /= l.lipo_map.maxCoeff();

  // G_j - T^_f = omega (T_f^j - T^_f), then an uncentred PCA (zero offset = the neutral head).
  const Eigen::VectorXd neutral = flat(l.neutral_face);
  Eigen::MatrixXd offsets(static_cast<Eigen::Index>(l.faces.size()), 3 * nv);
  for (std::size_t j = 0; j < l.faces.size(); ++j) {
    Eigen::VectorXd d = flat(l.faces[j]) - neutral;
    for (Eigen::Index i = 0; i < nv; ++i) d.segment<3>(3 * i) *= l.lipo_map(i);
    offsets.row(static_cast<Eigen::Index>(j)) = d.transpose();
  }
  const int k = std::min<int>(o.num_components, static_cast<int>(l.faces.size()) - 1);
  const Pca p = pca(offsets, k, /*centred=*/false);
  l.components = p.components;
  l.sd = p.variance.cwiseSqrt();
  SCULPTOR_CHECK(l.sd(0) > 0, NumericalError, "lipo: the scans' faces do not differ over the skull");
  l.scan_delta = offsets * l.components;
  for (Eigen::Index c = 0; c < l.scan_delta.cols(); ++c) l.scan_delta.col(c) /= l.sd(c);
  spdlog::info("lipo: skull from scan {} (face RMS {:.2f} mm); first puffiness component sd {:.2f} mm (norm over the face)",
               l.skull_scan, l.fit_rms_mm[static_cast<std::size_t>(l.skull_scan)], l.sd(0));
  return l;
}

LipoFace lipo_face(const LipoModel& l, const Eigen::VectorXd& delta) {
  SCULPTOR_CHECK(l.skull_index && l.components.cols() > 0, InvalidArgument, "lipo_face: the lipo model is empty");
  SCULPTOR_CHECK(delta.size() <= l.components.cols() && delta.allFinite(), InvalidArgument,
                 "lipo_face: {} coefficients given, the lipo model has {} components", delta.size(),
                 l.components.cols());
  Eigen::VectorXd x = flat(l.neutral_face);
  for (Eigen::Index c = 0; c < delta.size(); ++c) x += l.components.col(c) * (delta(c) * l.sd(c));
  LipoFace out;
  out.face = l.neutral_face;
  for (Eigen::Index i = 0; i < out.face.V.rows(); ++i) {
    Eigen::Vector3d p = x.segment<3>(3 * i);
    // The collision check: outside the closed skull by at least the clearance, along its normal.
    // Pushed out along the normal until the clearance holds (a push can bring the point near
    // another piece of bone: teeth, the other jaw); a few rounds.
    bool moved = false;
    for (int round = 0; round < 8; ++round) {
      const SurfacePoint cp = l.skull_index->closest_point(p);
      Eigen::Vector3d n = cp.normal;
      if (n.squaredNorm() < 0.25) {  // a degenerate vertex normal: the triangle's
        const Eigen::Vector3i t = l.skull.F.row(cp.face).transpose();
        n = (l.skull.V.row(t(1)) - l.skull.V.row(t(0))).cross(l.skull.V.row(t(2)) - l.skull.V.row(t(0))).normalized();
      }
      if ((p - cp.point).dot(n) >= 0.999 * l.clearance_mm) break;
      p = cp.point + l.clearance_mm * n;
      moved = true;
    }
    out.pushed += moved ? 1 : 0;
    out.face.V.row(i) = p.transpose();
  }
  return out;
}

nlohmann::json LipoModel::report() const {
  nlohmann::json j;
  j["energy"] = "omega_i = 1/N sum_j min_u |v_ij - u|^2 (max-normalised); E_lipo = omega |G - T_f|^2 + (1 - omega) "
                "|G - T^_f|^2";
  j["fit_rms_mm"] = fit_rms_mm;
  j["skull_scan"] = skull_scan;
  j["component_sd_mm"] = std::vector<double>(sd.data(), sd.data() + sd.size());
  for (Eigen::Index r = 0; r < scan_delta.rows(); ++r) {
    std::vector<double> row;
    for (Eigen::Index c = 0; c < scan_delta.cols(); ++c) row.push_back(scan_delta(r, c));
    j["scan_delta"].push_back(row);
  }
  j["clearance_mm"] = clearance_mm;
  j["lipo_map"] = map == LipoMap::Depth ? "depth (paper)" : "variation";
  return j;
}

}  // namespace sculptor
