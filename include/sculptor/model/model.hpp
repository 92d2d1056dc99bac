#pragma once
// The SCULPTOR parametric head (DESIGN.md §2, paper eq. (1)-(2)):
//   G = LBS(W, J(beta, gamma), T_p),  T_p = T + S beta + D gamma + P (R(theta_jaw) - I) + E phi,
//   J(beta, gamma) = Jreg (T + S beta + D gamma).
// Units are millimetres; +X to the subject's left, +Y up, +Z out of the face.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

namespace sculptor {

// Dense blend-shape basis with one row per vertex coordinate (3v + xyz) and one column per
// component. Column-major: each component's displacement field is contiguous, which is the
// [K,V,3] C-order array of the model file (and of the official release) verbatim, and lets a
// batch-1 evaluation stream each component once with vectorised multiply-adds.
using BasisMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;
using VerticesF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;

inline constexpr int kNumJoints = 2;  // root (global head) and jaw
inline constexpr int kRootJoint = 0;
inline constexpr int kJawJoint = 1;
inline constexpr int kNumPoseFeatures = 9;  // (R_jaw - I), row-major
inline constexpr int kModelFormatMajor = 1;
inline constexpr int kModelFormatMinor = 0;

// One mesh part (mandible, maxilla, face) of the joint vertex array.
struct ModelPart {
  std::string name;
  int first_vertex = 0;  // parts are contiguous vertex ranges, in the order of `parts`
  int num_vertices = 0;
  Eigen::MatrixX3i faces;  // triangles, indices local to the part (0 = first_vertex)
};

// Named points on the mesh; each point is a barycentric combination of three vertices
// (a vertex landmark has weights (1,0,0)).
struct LandmarkGroup {
  std::string name;                // "skeletal", "facial", "ibug68", "condyle_left", ...
  std::vector<std::string> names;  // one per point
  Eigen::MatrixX3i vertices;       // global vertex ids
  Eigen::MatrixX3f weights;        // barycentric weights, rows sum to 1
};

struct SculptorModel {
  VerticesF v_template;  // T [V,3], mm
  std::vector<ModelPart> parts;
  BasisMatrix shapedirs;  // S [3V, n_shape]
  BasisMatrix traitdirs;  // D [3V, n_trait]
  BasisMatrix exprdirs;   // E [3*V_face, n_expr], rows of the face part only; may be empty
  BasisMatrix posedirs;   // P [3V, 9], driven by (R_jaw - I)
  Eigen::Matrix<float, Eigen::Dynamic, kNumJoints, Eigen::RowMajor> lbs_weights;  // W [V,2]
  Eigen::SparseMatrix<float, Eigen::RowMajor> joint_regressor;                    // Jreg [2, V]
  std::vector<LandmarkGroup> landmarks;

  // Appearance A(alpha) = tex_mean + tex_basis alpha in the face's UV layout; may be empty.
  // Texels in C order [H, W, 3], row 0 the top of the image (v = 1), RGB in [0, 1]; basis
  // columns are scaled by the component's standard deviation (alpha ~ N(0, 1)).
  Eigen::MatrixX2f uv;        // per face-part vertex
  Eigen::MatrixXf tex_mean;   // [1, H*W*3]
  Eigen::MatrixXf tex_basis;  // [H*W*3, n_appearance]
  int tex_width = 0, tex_height = 0;
  std::string appearance_source;  // what the basis was learned from (meta.appearance_source)

  // Provenance and notes carried in the file's meta JSON.
  std::string name = "sculptor";
  std::string provenance;
  // Fraction of the training variance each stored component explains (learned models; empty
  // when unknown, e.g. for the official release).
  std::vector<double> shape_explained_variance, trait_explained_variance,
      appearance_explained_variance;
  bool posedirs_learned = false;  // false: P is zero (no pose correctives learned yet)
  // One name per expression component (meta.expression_names; ICT-FaceKit's "jawOpen", ...), or
  // empty when the components are unnamed.
  std::vector<std::string> expression_names;

  int num_vertices() const { return static_cast<int>(v_template.rows()); }
  int num_shape() const { return static_cast<int>(shapedirs.cols()); }
  int num_trait() const { return static_cast<int>(traitdirs.cols()); }
  int num_expression() const { return static_cast<int>(exprdirs.cols()); }
  int num_appearance() const { return static_cast<int>(tex_basis.cols()); }
  // Index into parts by name, or -1.
  int find_part(const std::string& part_name) const;
  const LandmarkGroup* find_landmarks(const std::string& group_name) const;
  // Bytes held by the arrays (the size a loaded model should not exceed by much).
  std::size_t array_bytes() const;
};

// Checks every array's shape against the others and that values are finite and indices in
// range. Throws FormatError naming `context` (usually the file) and the field.
void validate_model(const SculptorModel& model, const std::string& context);

// Jaw joint definition of the paper: the midpoint of the two mandibular condyles, each the mean
// of a labelled vertex set. Returns a [2,V] regressor whose root row equals the jaw row.
Eigen::SparseMatrix<float, Eigen::RowMajor> condyle_midpoint_regressor(
    int num_vertices, const std::vector<int>& condyle_left, const std::vector<int>& condyle_right);

}  // namespace sculptor
