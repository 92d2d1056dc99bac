// Fitting to unregistered meshes (model/mesh_fit.hpp) on the virtual LUCY: the registered scans
// of held-out subjects re-meshed (VTK subdivision + quadric decimation: the same surface, other
// vertices, as a segmented scan would have) and moved rigidly, fitted by closest points with a
// model learned from the other subjects; compared with the vertex-to-vertex fit of the same
// registered scans (the truth).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/core/triangle_bvh.hpp"
#include "sculptor/eval/metrics.hpp"
#include "sculptor/learning/learn.hpp"
#include "sculptor/model/fit.hpp"
#include "sculptor/model/mesh_fit.hpp"
#include "sculptor/remesh/remesh.hpp"

namespace sa = sculptor::anatomy;
namespace se = sculptor::eval;
namespace sl = sculptor::learning;

namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

// The named parts of a scan in the model's topology, re-meshed to about 1.5x their vertex
// counts and moved by (R, t).
std::vector<sculptor::ScanSurface> remeshed(const sculptor::SculptorModel& m, const Eigen::VectorXd& x,
                                            const std::vector<std::string>& parts,
                                            const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  std::vector<sculptor::ScanSurface> out;
  for (const std::string& name : parts) {
    const sculptor::ModelPart& p = m.parts[static_cast<std::size_t>(m.find_part(name))];
    sculptor::TriMesh mesh;
    mesh.V.resize(p.num_vertices, 3);
    for (int v = 0; v < p.num_vertices; ++v) mesh.V.row(v) = x.segment<3>(3 * (p.first_vertex + v)).transpose();
    mesh.F = p.faces;
    sculptor::remesh::RemeshOptions ro;
    ro.target_vertices = p.num_vertices * 3 / 2;
    const sculptor::TriMesh r = sculptor::remesh::remesh(mesh, ro);
    out.push_back({name, Eigen::MatrixX3d((r.V * R.transpose()).rowwise() + t.transpose()), r.F});
  }
  return out;
}

double part_rmse(const sculptor::SculptorModel& m, const std::string& name, const Eigen::VectorXd& a,
                 const Eigen::VectorXd& b) {
  const sculptor::ModelPart& p = m.parts[static_cast<std::size_t>(m.find_part(name))];
  const Eigen::Index r0 = 3 * p.first_vertex, n = 3 * p.num_vertices;
  return sculptor::distance_stats(se::vertex_distances(a.segment(r0, n), b.segment(r0, n))).rms_mm;
}

struct Lucy {
  sl::RegisteredDataset data;
  sculptor::SculptorModel model;
  sl::SyntheticDatasetOptions options;
  static constexpr int kTrain = 13;
};

const Lucy& lucy() {
  static const Lucy l = [] {
    Lucy x;
    x.options.num_subjects = 18;
    x.options.seed = 5;
    x.options.resolution = sa::AnatomyResolution::coarse();
    x.options.jaw_open_fraction = 0.5;
    x.options.expression_fraction = 0;
    x.options.nonneutral_fraction = 0;
    x.data = sl::synthetic_dataset(x.options);
    std::vector<int> rows;
    for (int i = 0; i < Lucy::kTrain; ++i) rows.push_back(i);
    sl::LearnOptions lo;
    lo.num_shape = lo.num_trait = -1;
    x.model = sl::learn_model(x.data.subset(rows), lo);
    return x;
  }();
  return l;
}


// Every part of the held-out pre-op scans, re-meshed; fitted by closest points and vertex to
// vertex (the registered scans), mean over 5 subjects x 3 parts.
struct Comparison {
  double registered = 0, closest = 0;  // vertex RMSE to the truth, mm
  double worst_surface = 0;            // model -> scan RMS, worst part, mm
  double worst_rot_deg = 0, worst_trans_mm = 0;
};

Comparison compare(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, bool rigid) {
  const Lucy& l = lucy();
  const sculptor::LinearFitter registered(l.model);
  const std::vector<std::string> parts = {"mandible", "maxilla", "face"};
  sculptor::MeshFitOptions mo;
  mo.rigid = rigid;
  Comparison c;
  int n = 0;
  for (int i = Lucy::kTrain; i < l.data.num_subjects(); ++i) {
    const Eigen::VectorXd truth = l.data.pre.row(i).transpose();
    const Eigen::VectorXd a = registered.fit(truth).vertices;
    const sculptor::MeshFitResult b =
        sculptor::fit_to_surfaces(l.model, remeshed(l.model, truth, parts, R, t), {}, {}, mo);
    const double rot = Eigen::AngleAxisd(b.rotation * R).angle() * kDeg;
    const double trans = (b.rotation * t + b.translation).norm();
    std::printf("subject %d (%zu rounds%s): rotation error %.3f deg, translation %.3f mm\n", i,
                b.rounds.size(), b.converged ? "" : ", not converged", rot, trans);
    for (std::size_t p = 0; p < parts.size(); ++p) {
      const double ra = part_rmse(l.model, parts[p], a, truth);
      const double rb = part_rmse(l.model, parts[p], b.fit.vertices, truth);
      const sculptor::MeshFitPart& fp = b.parts[p];
      std::printf("  %-8s vertex RMSE registered %.3f, closest points %.3f mm; surface %.3f / %.3f mm\n",
                  parts[p].c_str(), ra, rb, fp.model_to_scan_rms_mm, fp.scan_to_model_rms_mm);
      c.registered += ra, c.closest += rb;
      c.worst_surface = std::max(c.worst_surface, fp.model_to_scan_rms_mm);
    }
    c.worst_rot_deg = std::max(c.worst_rot_deg, rot);
    c.worst_trans_mm = std::max(c.worst_trans_mm, trans);
    n += 3;
  }
  c.registered /= n, c.closest /= n;
  std::printf("vertex RMSE registered %.3f vs closest points %.3f mm; worst model->scan %.3f mm, "
              "rotation %.3f deg, translation %.3f mm\n",
              c.registered, c.closest, c.worst_surface, c.worst_rot_deg, c.worst_trans_mm);
  return c;
}

}  // namespace

// Scans in the model frame (rigid placement known). Measured: vertex RMSE 2.80 (closest points)
// vs 1.72 mm (registered); the difference is sliding along the surface, which closest points
// cannot see (every part is within 1 mm of its scan).
TEST(MeshFitLucy, InFrameScansFitNearTheRegisteredFit) {
  const Comparison c = compare(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), false);
  EXPECT_LT(c.closest, 2.0 * c.registered);
  EXPECT_LT(c.worst_surface, 1.0);
}

// Scans moved 5.7 deg and 5.4 mm, the placement fitted with the shape. Measured: worst rotation
// error 2.45 deg, translation 3.9 mm, vertex RMSE 3.60 vs 1.72 mm: a 12 + 13 component model from
// 13 subjects fits the surface better slightly turned (with 40 training subjects: 0.8 deg, 2.2 mm).
TEST(MeshFitLucy, MovedScansArePlacedBack) {
  const Eigen::Matrix3d R = sculptor::rodrigues(Eigen::Vector3d(0.05, 0.07, -0.04));
  const Eigen::Vector3d t(3.0, -4.0, 2.0);
  const Comparison c = compare(R, t, true);
  EXPECT_LT(c.worst_rot_deg, 3.5);
  EXPECT_LT(c.worst_trans_mm, 5.0);
  EXPECT_LT(c.closest, 2.5 * c.registered);
  EXPECT_LT(c.worst_surface, 1.0);
}

// The held-out jaw-open scans re-meshed, face only, in the model frame: the closest-point fit
// with pose finds the opening and predicts the mandible. Measured (2 scans, 24.8 and 21.3 deg):
// opening within 0.59 deg, face vertex RMSE 17.9 -> 1.8 mm, predicted mandible 26.2 -> 4.2 mm.
TEST(MeshFitLucy, JawOpenFaceScansFitWithPose) {
  const Lucy& l = lucy();
  int n = 0;
  double face0 = 0, face1 = 0, mand0 = 0, mand1 = 0, worst_angle = 0;
  for (const sl::PosedScan& ps : l.data.posed) {
    if (ps.subject < Lucy::kTrain) continue;
    sculptor::MeshFitOptions o;
    o.rigid = false;  // a face alone cannot place the skull: the scan is in the model frame
    const auto scans = remeshed(l.model, ps.vertices, {"face"}, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
    const sculptor::MeshFitResult closed = sculptor::fit_to_surfaces(l.model, scans, {}, {}, o);
    o.pose = true;
    const sculptor::MeshFitResult posed = sculptor::fit_to_surfaces(l.model, scans, {}, {}, o);
    const double truth = ps.truth.at("opening_deg").get<double>();
    const double angle = posed.fit.jaw_rot.norm() * kDeg;
    const double f0 = part_rmse(l.model, "face", closed.fit.vertices, ps.vertices);
    const double f1 = part_rmse(l.model, "face", posed.fit.vertices, ps.vertices);
    const double m0 = part_rmse(l.model, "mandible", closed.fit.vertices, ps.vertices);
    const double m1 = part_rmse(l.model, "mandible", posed.fit.vertices, ps.vertices);
    std::printf("subject %d, opening %.2f deg: fitted %.2f deg (%zu rounds); face vertex RMSE %.3f -> "
                "%.3f mm, mandible (predicted) %.3f -> %.3f mm\n",
                ps.subject, truth, angle, posed.rounds.size(), f0, f1, m0, m1);
    face0 += f0, face1 += f1, mand0 += m0, mand1 += m1;
    worst_angle = std::max(worst_angle, std::abs(angle - std::abs(truth)));
    ++n;
  }
  ASSERT_GE(n, 2) << "too few held-out jaw-open scans";
  std::printf("%d scans: face %.3f -> %.3f mm, mandible %.3f -> %.3f mm, worst opening error %.2f deg\n",
              n, face0 / n, face1 / n, mand0 / n, mand1 / n, worst_angle);
  EXPECT_LT(face1, 0.3 * face0);
  EXPECT_LT(mand1, 0.4 * mand0);
  EXPECT_LT(worst_angle, 2.0);
}
