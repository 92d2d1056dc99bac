#include "sculptor/model/rig_export.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/model/mesh_export.hpp"
#include "sculptor/model/params_io.hpp"

namespace sculptor {
namespace {

using RowVerticesF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;

constexpr double kMetresPerMillimetre = 0.001;  // glTF's unit (io::write_skinned_glb scales)

int component_count(int requested, int available) {
  return requested < 0 ? available : std::min(requested, available);
}

// Coefficient k of v, 0 past its end (ModelParams pads short vectors with zeros).
double coefficient(const Eigen::VectorXf& v, int k) {
  return k < v.size() ? v(k) : 0.0;
}

// v with its first `count` entries zeroed: what the bind mesh keeps of the coefficients that
// are not morph targets.
Eigen::VectorXf without_leading(const Eigen::VectorXf& v, int count) {
  Eigen::VectorXf out = v;
  out.head(std::min<Eigen::Index>(count, out.size())).setZero();
  return out;
}

// Rows [first, first + n) of basis column k as an n x 3 offset field.
Eigen::MatrixX3d basis_offsets(const BasisMatrix& basis, int k, int first, int n) {
  return Eigen::Map<const RowVerticesF>(
             basis.col(k).data() + 3 * static_cast<std::ptrdiff_t>(first), n, 3)
      .cast<double>();
}

// Jreg applied to basis column k: how the joints move per unit coefficient (mm), [joint][xyz].
nlohmann::json joint_offsets(const SculptorModel& m, const BasisMatrix& basis, int k) {
  nlohmann::json out = nlohmann::json::array();
  for (int j = 0; j < kNumJoints; ++j) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (Eigen::SparseMatrix<float, Eigen::RowMajor>::InnerIterator it(m.joint_regressor, j); it;
         ++it)
      for (int c = 0; c < 3; ++c) d(c) += it.value() * basis(3 * it.col() + c, k);
    d *= kMetresPerMillimetre;
    out.push_back({d.x(), d.y(), d.z()});
  }
  return out;
}

}  // namespace

void RigExportOptions::validate() const {
  SCULPTOR_CHECK(num_shape >= -1 && num_trait >= -1 && num_expression >= -1, InvalidArgument,
                 "RigExportOptions: num_shape {}, num_trait {}, num_expression {}; expected counts "
                 ">= 0, or -1 for all",
                 num_shape, num_trait, num_expression);
  SCULPTOR_CHECK(face_texture_png.empty() ||
                     (face_texture_png.size() > 8 && face_texture_png.compare(1, 3, "PNG") == 0),
                 InvalidArgument, "RigExportOptions.face_texture_png is not PNG data");
}

std::string shape_target_name(int k) {
  return fmt::format("Shape{:03d}", k);
}
std::string trait_target_name(int k) {
  return fmt::format("Trait{:03d}", k);
}
std::string expression_target_name(int k, const std::string& name) {
  return name.empty() ? fmt::format("Exp{:03d}", k) : fmt::format("Exp{:03d}_{}", k, name);
}
std::string pose_target_name(int row, int col) {
  return fmt::format("Pose{}{}", row, col);
}

io::GlbSkinnedMesh rigged_head(const SculptorModel& model, const ModelParams& params,
                               const RigExportOptions& options) {
  options.validate();
  const int ns = component_count(options.num_shape, model.num_shape());
  const int nt = component_count(options.num_trait, model.num_trait());
  const int ne = component_count(options.num_expression, model.num_expression());
  const int face = model.find_part("face");
  SCULPTOR_CHECK(ne == 0 || face >= 0, InvalidArgument,
                 "rigged_head: model '{}' has expressions but no face part", model.name);

  // J(beta, gamma): the joints of the unposed shape (also checks the parameters' lengths).
  ModelParams shaped;
  shaped.shape = params.shape;
  shaped.trait = params.trait;
  shaped.expression = params.expression;
  const ForwardBatch rest = evaluate_batch(model, {shaped});
  const Eigen::Vector3d J0 = rest.joints.row(0).segment<3>(0).cast<double>().transpose();
  const Eigen::Vector3d J1 = rest.joints.row(0).segment<3>(3).cast<double>().transpose();
  // The bind mesh: T + the components that are not targets (their coefficients baked in).
  ModelParams residual;
  residual.shape = without_leading(params.shape, ns);
  residual.trait = without_leading(params.trait, nt);
  residual.expression = without_leading(params.expression, ne);
  const VerticesF bind = shaped_template(model, residual);

  const Eigen::Matrix3d R_jaw = rodrigues(params.jaw_rot.cast<double>());
  const Eigen::Matrix3d pose_feature = R_jaw - Eigen::Matrix3d::Identity();  // (R - I), row-major
  io::GlbSkinnedMesh out;
  out.name = "head";
  for (int p = 0; p < static_cast<int>(model.parts.size()); ++p) {
    const ModelPart& mp = model.parts[static_cast<std::size_t>(p)];
    io::GlbPart part = glb_part(model, p, bind.data(), p == face ? options.face_texture_png : "");
    part.joint_weights =
        model.lbs_weights.middleRows(mp.first_vertex, mp.num_vertices).cast<double>();
    const int first = mp.first_vertex, n = mp.num_vertices;
    for (int k = 0; k < ns; ++k)
      part.morph_targets.push_back({shape_target_name(k),
                                    basis_offsets(model.shapedirs, k, first, n),
                                    coefficient(params.shape, k)});
    for (int k = 0; k < nt; ++k)
      part.morph_targets.push_back({trait_target_name(k),
                                    basis_offsets(model.traitdirs, k, first, n),
                                    coefficient(params.trait, k)});
    for (int k = 0; k < ne; ++k) {
      const std::string name = expression_target_name(
          k, k < static_cast<int>(model.expression_names.size()) ? model.expression_names[k] : "");
      // E holds the face's rows only; the bone parts get zero targets (no data in the file).
      part.morph_targets.push_back(
          {name, p == face ? basis_offsets(model.exprdirs, k, 0, n) : Eigen::MatrixX3d::Zero(n, 3),
           coefficient(params.expression, k)});
    }
    if (options.pose_correctives) {
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          const int k = 3 * r + c;
          part.morph_targets.push_back({pose_target_name(r, c),
                                        model.posedirs.cols() == kNumPoseFeatures
                                            ? basis_offsets(model.posedirs, k, first, n)
                                            : Eigen::MatrixX3d::Zero(n, 3),
                                        pose_feature(r, c)});
        }
    }
    out.parts.push_back(std::move(part));
  }

  // The pose the file opens in, as node transforms: the root rotates by R0 about J0 and carries
  // the global translation; the jaw, its child, sits at J1 - J0 + jaw_trans in the root's frame
  // and rotates by R_jaw about itself (evaluate.cpp's skinning_transforms).
  io::GlbJoint root;
  root.name = "root";
  root.bind_position = J0;
  root.translation = J0 + params.transl.cast<double>();
  root.rotation = Eigen::Quaterniond(rodrigues(params.global_rot.cast<double>())).normalized();
  io::GlbJoint jaw;
  jaw.name = "jaw";
  jaw.parent = 0;
  jaw.bind_position = J1;
  jaw.translation = J1 - J0 + params.jaw_trans.cast<double>();
  jaw.rotation = Eigen::Quaterniond(R_jaw).normalized();
  out.joints = {root, jaw};

  nlohmann::json joints_move = nlohmann::json::object();
  for (int k = 0; k < ns; ++k)
    joints_move[shape_target_name(k)] = joint_offsets(model, model.shapedirs, k);
  for (int k = 0; k < nt; ++k)
    joints_move[trait_target_name(k)] = joint_offsets(model, model.traitdirs, k);
  const nlohmann::json extras = {
      {"sculptor",
       {{"format", "sculptor-rig"},
        {"version", 1},
        {"model", model.name},
        {"units", "metres (the model's millimetres x 0.001)"},
        {"joints", {"root", "jaw"}},
        {"bindJoints",
         {{J0.x() * kMetresPerMillimetre, J0.y() * kMetresPerMillimetre,
           J0.z() * kMetresPerMillimetre},
          {J1.x() * kMetresPerMillimetre, J1.y() * kMetresPerMillimetre,
           J1.z() * kMetresPerMillimetre}}},
        {"jointOffsets", joints_move},
        {"poseTargets", "PoseRC = (R - I)[R][C], R the jaw bone's local rotation matrix"},
        {"params", params_to_json(params)}}}};
  out.extras_json = extras.dump();
  return out;
}

void write_rigged_glb(const std::filesystem::path& path, const SculptorModel& model,
                      const ModelParams& params, const RigExportOptions& options) {
  const io::GlbSkinnedMesh rig = rigged_head(model, params, options);
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create folder: {}", path.parent_path().string(),
                 ec.message());
  io::write_skinned_glb(path, rig);
}

}  // namespace sculptor
