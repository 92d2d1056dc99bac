// submesh and largest_face_component (core/geometry.hpp) on two separate boxes.
#include <gtest/gtest.h>

#include "sculptor/core/geometry.hpp"
#include "sculptor/core/primitives.hpp"

namespace {

using namespace sculptor;

TEST(Geometry, LargestFaceComponentAndSubmeshKeepOnePiece) {
  const TriMesh box = box_mesh({0, 0, 0}, {1, 1, 1});
  const TriMesh ball = icosphere_mesh(1, 1.0, {5, 0, 0});  // 80 triangles against the box's 12
  TriMesh both;
  both.V.resize(box.V.rows() + ball.V.rows(), 3);
  both.V << box.V, ball.V;
  both.F.resize(box.F.rows() + ball.F.rows(), 3);
  both.F << box.F, (ball.F.array() + static_cast<int>(box.V.rows())).matrix();
  const std::vector<int> faces = largest_face_component(both.F, both.num_vertices());
  ASSERT_EQ(faces.size(), static_cast<std::size_t>(ball.F.rows()));
  EXPECT_EQ(faces.front(), box.F.rows());
  const TriMesh piece = submesh(both, faces);
  EXPECT_EQ(piece.num_vertices(), ball.num_vertices());
  EXPECT_EQ(piece.num_faces(), ball.num_faces());
  EXPECT_EQ(count_nonmanifold_edges(piece.F), 0);
  EXPECT_NEAR(piece.V.col(0).mean(), 5.0, 1e-9);
  EXPECT_EQ(submesh(both, {}).num_vertices(), 0);
  EXPECT_TRUE(largest_face_component(Eigen::MatrixX3i(0, 3), 0).empty());
}

}  // namespace
