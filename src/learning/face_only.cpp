#include "sculptor/learning/face_only.hpp"

#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/model/fit.hpp"

namespace sculptor::learning {

void FaceOnlyOptions::validate() const {
  SCULPTOR_CHECK(count >= 0 && identity_sd > 0 && std::isfinite(identity_sd), InvalidArgument,
                 "FaceOnlyOptions: count {} must be >= 0 and identity_sd {} > 0", count, identity_sd);
}

TriMesh mean_face(const SculptorModel& m, Eigen::VectorXi* ibug68) {
  const ModelPart* face = nullptr;
  for (const ModelPart& p : m.parts)
    if (p.name == "face") face = &p;
  SCULPTOR_CHECK(face != nullptr, InvalidArgument, "mean_face: the model has no 'face' part");
  TriMesh t;
  t.V = m.v_template.middleRows(face->first_vertex, face->num_vertices).cast<double>();
  t.F = face->faces;
  if (ibug68) {
    ibug68->resize(0);
    for (const LandmarkGroup& g : m.landmarks)
      if (g.name == "ibug68") *ibug68 = g.vertices.col(0).array() - face->first_vertex;
    SCULPTOR_CHECK(ibug68->size() == 68, InvalidArgument, "mean_face: the model has no 68 iBUG landmarks");
  }
  return t;
}

Eigen::MatrixXd face_only_subjects(const SculptorModel& m, const ExpressionBasis& identity,
                                   const FaceOnlyOptions& o) {
  o.validate();
  const TriMesh face = mean_face(m, nullptr);
  const Eigen::Index nf = 3 * face.num_vertices();
  SCULPTOR_CHECK(identity.E.rows() == nf, InvalidArgument,
                 "face_only_subjects: identity basis has {} rows, the model's face {}", identity.E.rows(), nf);
  Eigen::Index f0 = 0;
  for (const ModelPart& p : m.parts)
    if (p.name == "face") f0 = 3 * p.first_vertex;
  FitOptions fo;
  fo.parts = {"face"};
  const LinearFitter fitter(m, fo);
  const Eigen::VectorXd mean = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 1>>(
                                   m.v_template.data(), 3 * m.num_vertices())
                                   .cast<double>();
  std::mt19937_64 rng(o.seed ^ 0x66616365ULL);  // "face"
  std::normal_distribution<double> normal(0.0, o.identity_sd);
  Eigen::MatrixXd rows(o.count, 3 * m.num_vertices());
  for (int i = 0; i < o.count; ++i) {
    Eigen::VectorXd w(identity.E.cols());
    for (Eigen::Index k = 0; k < w.size(); ++k) w(k) = normal(rng);
    Eigen::VectorXd target = mean;
    target.segment(f0, nf) += identity.E * w;
    FitResult fit = fitter.fit(target);
    fit.vertices.segment(f0, nf) = target.segment(f0, nf);  // the face is the sample itself
    rows.row(i) = fit.vertices.transpose();
  }
  return rows;
}

}  // namespace sculptor::learning
