#pragma once
// Test helper shared by the pose-learning suites: the model's forward pass with `neutral` as its
// template (the model's W and P, no shape or trait), jaw pose (R, t).
#include <Eigen/Geometry>

#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor::test {

inline Eigen::VectorXd model_posed(SculptorModel m, const Eigen::VectorXd& neutral, const Eigen::Matrix3d& R,
                                   const Eigen::Vector3d& t) {
  m.v_template = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
                     neutral.data(), neutral.size() / 3, 3)
                     .cast<float>();
  m.shapedirs.setZero(m.shapedirs.rows(), 0);
  m.traitdirs.setZero(m.traitdirs.rows(), 0);
  ModelParams p;
  const Eigen::AngleAxisd aa(R);
  p.jaw_rot = (aa.angle() * aa.axis()).cast<float>();
  p.jaw_trans = t.cast<float>();
  const VerticesF v = evaluate(m, p);
  return Eigen::Map<const Eigen::VectorXf>(v.data(), v.size()).cast<double>();
}

}  // namespace sculptor::test
