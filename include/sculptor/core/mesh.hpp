#pragma once
// Plain mesh data (STYLE.md: a V,F pair with optional attributes).
#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace sculptor {

using MatrixX3u8 = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>;

// A named run of consecutive triangles (an OBJ `g`/`o` group, a glTF node).
struct FaceGroup {
  std::string name;
  int first_face = 0;
  int face_count = 0;
};

struct TriMesh {
  Eigen::MatrixX3d V;  // vertex positions, mm
  Eigen::MatrixX3i F;  // triangles, indices into V, counter-clockwise = outward

  // Optional attributes; empty when absent.
  Eigen::MatrixX2d UV;    // texture coordinates
  Eigen::MatrixX3i F_uv;  // per-corner indices into UV (same rows as F)
  Eigen::MatrixX3d N;     // normals
  Eigen::MatrixX3i F_n;   // per-corner indices into N (same rows as F)
  MatrixX3u8 colors;      // per-vertex RGB
  std::map<std::string, Eigen::VectorXd> vertex_scalars;  // per-vertex values (PLY properties)
  std::vector<FaceGroup> groups;                          // OBJ groups, in face order

  int num_vertices() const { return static_cast<int>(V.rows()); }
  int num_faces() const { return static_cast<int>(F.rows()); }
};

}  // namespace sculptor
