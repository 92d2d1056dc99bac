#pragma once
// Scans with the jaw open (synthetic LUCY): the mandible moves rigidly about the condyle
// midpoint (the model's jaw joint), the face follows by a ground-truth soft-tissue weight field
// and bulges where it stretches. The deformation has exactly the structure of the model's
// LBS + pose correctives (paper eq. (2)), so learning W and P from such scans can be tested
// against the generator's own field:
//   x' = (1 - w_v) y + w_v (R (y - J) + J + t),   y = x + kappa_v (1 - R_yy) n_v,
// w_v the jaw weight of face vertex v (1 on the mandible, 0 on the maxilla), n_v its normal.
#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>

#include "sculptor/anatomy/anatomy.hpp"

namespace sculptor::anatomy {

struct JawPose {
  double opening_deg = 0.0;    // rotation about the bicondylar axis; + opens the mouth
  double protrusion_mm = 0.0;  // forward (+Z) translation of the mandible
  double lateral_mm = 0.0;     // toward the subject's left (+X)
  nlohmann::json to_json() const;
  void validate() const;  // opening within -5..40 deg, translations within +-10 mm
};

// Condyle midpoint: the mean of the two condyle vertex sets' centroids (as the model's
// joint regressor, model/model.hpp).
Eigen::Vector3d jaw_joint(const Subject& subject);
Eigen::Matrix3d jaw_rotation(const Subject& subject, const JawPose& pose);  // about the condyle axis

// The generator's face weights w_v and corrective magnitudes kappa_v (mm), per face vertex: a
// property of the topology (computed on the default subject of the subject's resolution), so
// the same anatomical point has the same weight in every subject, as in the model.
struct FaceJawField {
  Eigen::VectorXd weight;
  Eigen::VectorXd kappa_mm;
};
FaceJawField face_jaw_field(const Subject& subject);

// The subject scanned with its jaw in `pose` (maxilla unchanged, topology unchanged).
Subject pose_jaw(const Subject& neutral, const JawPose& pose);

// Opening 4-25 deg, protrusion -1..3 mm, lateral -1.5..1.5 mm (habitual opening ranges).
JawPose sample_jaw_pose(std::uint64_t seed);
// Whether the virtual LUCY subject of `seed` also has a jaw-open scan (about `fraction` of them).
bool has_jaw_open_scan(std::uint64_t seed, double fraction);

}  // namespace sculptor::anatomy
