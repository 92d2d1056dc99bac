#pragma once
// The expression basis E (paper: ICT-FaceKit's 53 expression shapes transferred to the
// template's face, used by neutralisation, eq. E_L, and by the model's E phi term). Transfer:
// ICT's neutral (cm -> mm) is aligned to our face by a similarity Procrustes on the 51 inner
// iBUG landmarks (the 17 jaw-contour points sit differently on the two meshes), then every face
// vertex takes the expression offsets of its closest point on ICT's skin (barycentric), rotated
// and scaled by the alignment, faded to zero where that point is far (no counterpart: neck,
// forehead beyond ICT's face, ears) or on ICT's boundary. No dense non-rigid registration: the
// offsets are smooth, so a few mm of shape mismatch moves them little (docs/learning.md).
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"

namespace sculptor::learning {

struct IctFaceKit {
  Eigen::MatrixX3d neutral;                 // mm, +Y up, +Z forward (ICT's axes)
  std::vector<Eigen::MatrixX3d> offsets;    // per expression: shape - neutral, mm
  std::vector<std::string> names;           // ARKit-style names, `offsets` order
  std::vector<Eigen::MatrixX3d> identity;   // per identity PCA mode: mode - neutral, mm (1 sd)
  Eigen::MatrixX3i skin_faces;              // triangles of the face and head skin only
  std::vector<int> ibug68;                  // vertex ids, Multi-PIE order
};

// Reads DIR/ict_facekit_shapes.npz (neutral, identity, expression), DIR/generic_neutral_mesh.obj (faces)
// and DIR/vertex_indices.json (names, idx_to_landmark_verts); throws IoError/FormatError naming
// the file and field.
IctFaceKit read_ict_facekit(const std::filesystem::path& dir);

struct ExpressionTransferOptions {
  double full_weight_mm = 3.0;  // closest-point distance with the full offset
  double zero_weight_mm = 8.0;  // ... and with none (linear in between)
  int smoothing_steps = 40;     // neighbour-averaging steps over the faded vertices
  void validate() const;
};

struct ExpressionBasis {
  Eigen::MatrixXd E;                // 3 V_face x n_expr (xyz interleaved), mm per unit weight
  std::vector<std::string> names;
  Eigen::VectorXd weight;           // per face vertex, the fade weight applied (0..1)
  double landmark_rms_mm = 0.0;     // residual of the landmark alignment
};

// `face`: the template face (model frame, mm); `face_ibug68`: its 68 iBUG vertex ids.
ExpressionBasis transfer_expressions(const TriMesh& face, const Eigen::VectorXi& face_ibug68,
                                     const IctFaceKit& ict, const ExpressionTransferOptions& options = {});
// The same transfer for ICT's identity modes (columns: 1 sd of each mode, names identity_000...).
ExpressionBasis transfer_identity(const TriMesh& face, const Eigen::VectorXi& face_ibug68,
                                  const IctFaceKit& ict, const ExpressionTransferOptions& options = {});

}  // namespace sculptor::learning
