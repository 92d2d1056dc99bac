#include "sculptor/model/evaluate.hpp"

#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/core/rotation.hpp"
#include "sculptor/core/threads.hpp"
#include "sculptor/model/lbs.hpp"

namespace sculptor {
namespace {

using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Affine34f = Eigen::Matrix<float, 3, 4>;

// Vertices per work item of a batch: 512 vertices of a 60-component basis are 368 KiB, which
// stays in L2 while the batch's coefficients are applied and the block is skinned (256 and
// 1024 measured the same on this machine).
constexpr int kBlockVertices = 512;

void copy_padded(const Eigen::VectorXf& values, int count, const char* field, int b,
                 Eigen::Ref<RowMatrixF> out_row) {
  if (values.size() > count) {
    throw InvalidArgument(
        fmt::format("params[{}].{}: has {} values, the model has only {} components", b, field,
                    values.size(), count));
  }
  if (!values.allFinite()) {
    throw InvalidArgument(fmt::format("params[{}].{}: contains NaN or Inf", b, field));
  }
  out_row.setZero();
  if (values.size() > 0) out_row.leftCols(values.size()) = values.transpose();
}

void check_finite(const Eigen::Vector3f& v, const char* field, int b) {
  if (!v.allFinite()) {
    throw InvalidArgument(fmt::format("params[{}].{}: contains NaN or Inf", b, field));
  }
}

// Skinning matrices A_j = G_j - [0 | G_j (J_j, 0)] of the two-joint chain with parents [-1, 0]:
// G0 = [R0 | J0], G1 = G0 [R1 | J1 - J0 + jaw_trans]. The global translation is added last.
void skinning_transforms(const ModelParams& p, const Eigen::Vector3d& J0, const Eigen::Vector3d& J1,
                         Affine34f& A0, Affine34f& A1, Eigen::Vector3d& posed_J0,
                         Eigen::Vector3d& posed_J1) {
  const Eigen::Matrix3d R0 = rodrigues(p.global_rot.cast<double>());
  const Eigen::Matrix3d R1 = rodrigues(p.jaw_rot.cast<double>());
  const Eigen::Vector3d transl = p.transl.cast<double>();
  const Eigen::Matrix3d R01 = R0 * R1;
  posed_J0 = J0;
  posed_J1 = R0 * (J1 - J0 + p.jaw_trans.cast<double>()) + J0;
  Eigen::Matrix<double, 3, 4> a0, a1;
  a0 << R0, posed_J0 - R0 * J0 + transl;
  a1 << R01, posed_J1 - R01 * J1 + transl;
  A0 = a0.cast<float>();
  A1 = a1.cast<float>();
  posed_J0 += transl;
  posed_J1 += transl;
}

}  // namespace

ModelEvaluator::ModelEvaluator(const SculptorModel& model) : model_(model) {
  const int V = model.num_vertices();
  SCULPTOR_CHECK(model.joint_regressor.rows() == kNumJoints && model.joint_regressor.cols() == V,
                 InvalidArgument, "model: joint_regressor is {}x{}, expected {}x{}",
                 model.joint_regressor.rows(), model.joint_regressor.cols(), kNumJoints, V);
  // Jreg applied to the template and each basis column: joints cost O(K) per evaluation.
  // An all-zero P (a model without learned correctives) is skipped: it would add nothing but
  // 12 bytes per vertex of memory traffic.
  has_pose_correctives_ = model.posedirs.size() > 0 && (model.posedirs.array() != 0.0f).any();
  joint_template_.setZero();
  joint_shapedirs_.setZero(3 * kNumJoints, model.num_shape());
  joint_traitdirs_.setZero(3 * kNumJoints, model.num_trait());
  for (int j = 0; j < kNumJoints; ++j) {
    for (Eigen::SparseMatrix<float, Eigen::RowMajor>::InnerIterator it(model.joint_regressor, j);
         it; ++it) {
      const int v = static_cast<int>(it.col());
      const float w = it.value();
      for (int c = 0; c < 3; ++c) {
        joint_template_(3 * j + c) += w * model.v_template(v, c);
        if (model.num_shape() > 0)
          joint_shapedirs_.row(3 * j + c) += w * model.shapedirs.row(3 * v + c);
        if (model.num_trait() > 0)
          joint_traitdirs_.row(3 * j + c) += w * model.traitdirs.row(3 * v + c);
      }
    }
  }
}

void ModelEvaluator::evaluate(const std::vector<ModelParams>& params, ForwardBatch& out,
                              const EvaluateOptions& options) const {
  const SculptorModel& m = model_;
  const int B = static_cast<int>(params.size());
  const int V = m.num_vertices();
  const int ns = m.num_shape(), nt = m.num_trait(), ne = m.num_expression();
  SCULPTOR_CHECK(options.threads >= 0, InvalidArgument,
                 "EvaluateOptions.threads is {}, expected >= 0", options.threads);

  RowMatrixF Cs(B, ns), Ct(B, nt), Ce(B, ne), Cp(B, kNumPoseFeatures);
  std::vector<Affine34f> A0(B), A1(B);
  if (out.vertices.rows() != B || out.vertices.cols() != 3 * V) out.vertices.resize(B, 3 * V);
  out.joints.resize(B, 3 * kNumJoints);

  for (int b = 0; b < B; ++b) {
    const ModelParams& p = params[b];
    copy_padded(p.shape, ns, "shape", b, Cs.row(b));
    copy_padded(p.trait, nt, "trait", b, Ct.row(b));
    copy_padded(p.expression, ne, "expression", b, Ce.row(b));
    check_finite(p.global_rot, "global_rot", b);
    check_finite(p.jaw_rot, "jaw_rot", b);
    check_finite(p.jaw_trans, "jaw_trans", b);
    check_finite(p.transl, "transl", b);

    // J(beta, gamma) = Jreg (T + S beta + D gamma), paper eq. for J_p.
    Eigen::Matrix<float, 3 * kNumJoints, 1> J = joint_template_;
    if (ns > 0) J += joint_shapedirs_ * Cs.row(b).transpose();
    if (nt > 0) J += joint_traitdirs_ * Ct.row(b).transpose();
    const Eigen::Vector3d J0 = J.segment<3>(0).cast<double>();
    const Eigen::Vector3d J1 = J.segment<3>(3).cast<double>();

    // Pose feature (R_jaw - I), row-major, drives the correctives P.
    Cp.row(b) = pose_feature(rodrigues(p.jaw_rot.cast<double>())).cast<float>().transpose();

    Eigen::Vector3d posed_J0, posed_J1;
    skinning_transforms(p, J0, J1, A0[b], A1[b], posed_J0, posed_J1);
    out.joints.row(b).segment<3>(0) = posed_J0.cast<float>().transpose();
    out.joints.row(b).segment<3>(3) = posed_J1.cast<float>().transpose();
  }
  if (B == 0) return;

  const int face_part = m.find_part("face");
  const int face_first = (ne > 0 && face_part >= 0) ? m.parts[face_part].first_vertex : 0;
  const int face_end =
      (ne > 0 && face_part >= 0) ? face_first + m.parts[face_part].num_vertices : 0;
  const bool has_pose = has_pose_correctives_;
  const int threads = thread_count(options.threads);
  // One subject: a single block per thread, so that each basis column is read as one long
  // contiguous stream (the output segment, 3 x 4 bytes per vertex, stays in L2). Batches: small
  // blocks, so that a block of the bases stays in L2 while the GEMM applies all coefficients.
  const int block_vertices = B == 1 ? (V + threads - 1) / threads : kBlockVertices;
  const int num_blocks = (V + block_vertices - 1) / block_vertices;

#pragma omp parallel for num_threads(threads) schedule(static)
  for (int blk = 0; blk < num_blocks; ++blk) {
    const int v0 = blk * block_vertices;
    const int nv = std::min(block_vertices, V - v0);
    const int r0 = 3 * v0, nr = 3 * nv;
    auto Tp = out.vertices.middleCols(r0, nr);
    // T_p = T + D gamma + S beta + P (R - I) + E phi, for this block's rows of every subject.
    const Eigen::Map<const Eigen::RowVectorXf> tmpl(m.v_template.data() + r0, nr);
    Tp.rowwise() = tmpl;
    if (nt > 0) Tp.noalias() += Ct * m.traitdirs.middleRows(r0, nr).transpose();
    if (ns > 0) Tp.noalias() += Cs * m.shapedirs.middleRows(r0, nr).transpose();
    if (has_pose) Tp.noalias() += Cp * m.posedirs.middleRows(r0, nr).transpose();
    const int e0 = std::max(v0, face_first), e1 = std::min(v0 + nv, face_end);
    if (e1 > e0) {
      Tp.middleCols(3 * (e0 - v0), 3 * (e1 - e0)).noalias() +=
          Ce * m.exprdirs.middleRows(3 * (e0 - face_first), 3 * (e1 - e0)).transpose();
    }
    // v' = sum_j W[v,j] A_j (T_p[v], 1)
    for (int b = 0; b < B; ++b) {
      float* row = out.vertices.row(b).data() + r0;
      for (int i = 0; i < nv; ++i) {
        const Affine34f M = m.lbs_weights(v0 + i, 0) * A0[b] + m.lbs_weights(v0 + i, 1) * A1[b];
        Eigen::Map<Eigen::Vector3f> x(row + 3 * i);
        x = M.leftCols<3>() * x + M.col(3);
      }
    }
  }
}

ForwardBatch evaluate_batch(const SculptorModel& model, const std::vector<ModelParams>& params,
                            const EvaluateOptions& options) {
  ForwardBatch out;
  ModelEvaluator(model).evaluate(params, out, options);
  return out;
}

VerticesF evaluate(const SculptorModel& model, const ModelParams& params) {
  const ForwardBatch out = evaluate_batch(model, {params});
  return Eigen::Map<const VerticesF>(out.vertices.data(), model.num_vertices(), 3);
}

VerticesF shaped_template(const SculptorModel& model, const ModelParams& params) {
  ModelParams rest;
  rest.shape = params.shape;
  rest.trait = params.trait;
  rest.expression = params.expression;
  // With zero pose the skinning matrices are the identity and P (R - I) vanishes.
  return evaluate(model, rest);
}

}  // namespace sculptor
