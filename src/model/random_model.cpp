#include "sculptor/model/random_model.hpp"

#include <cmath>
#include <random>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

Eigen::MatrixX3i grid_faces(int rows, int cols) {
  Eigen::MatrixX3i F(2 * (rows - 1) * (cols - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < rows; ++i)
    for (int j = 0; j + 1 < cols; ++j) {
      const int a = i * cols + j, b = a + 1, c = a + cols, d = c + 1;
      F.row(f++) << a, c, b;
      F.row(f++) << b, c, d;
    }
  return F;
}

// Same surfaces as tests/reference/make_official_model.py: an arch, a dome and a shell.
Eigen::Vector3f surface_point(int part, double u, double v) {
  constexpr double pi = 3.14159265358979323846;
  double x, y, z;
  if (part == 0) {
    const double ang = pi * (0.1 + 0.8 * u), r = 45 + 4 * std::cos(2 * pi * v);
    x = r * std::cos(ang), z = r * std::sin(ang) - 20, y = -45 + 12 * std::sin(2 * pi * v);
  } else if (part == 1) {
    const double ang = pi * u;
    x = 50 * std::cos(ang) * (0.6 + 0.4 * v), z = 55 * std::sin(ang) * (0.6 + 0.4 * v) - 25;
    y = -20 + 40 * v;
  } else {
    const double th = pi * (0.05 + 0.9 * u), ph = pi * (0.1 + 0.8 * v);
    x = 75 * std::cos(ph), y = -90 * std::cos(th) + 5, z = 95 * std::sin(th) * std::sin(ph) - 30;
  }
  return Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
}

}  // namespace

SculptorModel make_random_model(const RandomModelOptions& o) {
  const int grid[3][2] = {{o.mandible_rows, o.mandible_cols},
                          {o.maxilla_rows, o.maxilla_cols},
                          {o.face_rows, o.face_cols}};
  for (const auto& g : grid)
    SCULPTOR_CHECK(g[0] >= 2 && g[1] >= 2, InvalidArgument,
                   "RandomModelOptions: part grids need at least 2x2 vertices, got {}x{}", g[0],
                   g[1]);
  SculptorModel m;
  m.name = "random-official-layout";
  m.provenance = fmt::format("make_random_model(seed={})", o.seed);
  const char* names[3] = {"mandible", "maxilla", "face"};
  int V = 0;
  for (int p = 0; p < 3; ++p) {
    m.parts.push_back({names[p], V, grid[p][0] * grid[p][1], grid_faces(grid[p][0], grid[p][1])});
    V += grid[p][0] * grid[p][1];
  }
  m.v_template.resize(V, 3);
  for (int p = 0; p < 3; ++p) {
    const int rows = grid[p][0], cols = grid[p][1];
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j)
        m.v_template.row(m.parts[p].first_vertex + i * cols + j) =
            surface_point(p, i / double(rows - 1), j / double(cols - 1)).transpose();
  }
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> phase(0.0, 2 * 3.14159265358979323846);
  // Smooth fields: amplitude * sin(x . freq + phase), per coordinate.
  auto smooth_basis = [&](int rows_v, int first_v, int K, double amplitude) {
    BasisMatrix B(3 * rows_v, K);
    for (int k = 0; k < K; ++k) {
      Eigen::Matrix3d freq;
      for (int i = 0; i < 9; ++i) freq(i / 3, i % 3) = normal(rng) / 60.0;
      const Eigen::Vector3d ph(phase(rng), phase(rng), phase(rng));
      const double a = amplitude / (1.0 + 0.3 * k);
      for (int v = 0; v < rows_v; ++v) {
        const Eigen::Vector3d x = m.v_template.row(first_v + v).cast<double>();
        const Eigen::Vector3d d = (freq.transpose() * x + ph).array().sin() * a;
        for (int c = 0; c < 3; ++c) B(3 * v + c, k) = static_cast<float>(d(c));
      }
    }
    return B;
  };
  m.shapedirs = smooth_basis(V, 0, o.num_shape, 3.0);
  m.traitdirs = smooth_basis(V, 0, o.num_trait, 2.0);
  const ModelPart& face = m.parts[2];
  if (o.num_expression > 0)
    m.exprdirs = smooth_basis(face.num_vertices, face.first_vertex, o.num_expression, 1.5);

  const ModelPart& mandible = m.parts[0];
  m.lbs_weights.setZero(V, kNumJoints);
  for (int v = 0; v < V; ++v) {
    float jaw = 0.0f;
    if (v < mandible.num_vertices) {
      jaw = 1.0f;
    } else if (v >= face.first_vertex) {
      jaw = std::clamp((-m.v_template(v, 1) - 10.0f) / 40.0f, 0.0f, 1.0f);  // lower face
    }
    m.lbs_weights(v, kJawJoint) = jaw;
    m.lbs_weights(v, kRootJoint) = 1.0f - jaw;
  }
  // Condyles: the two ends of the mandible arch (first and last two grid rows).
  std::vector<int> left, right;
  const int cols = o.mandible_cols;
  for (int i = 0; i < 2 * cols; ++i) {
    left.push_back(i);
    right.push_back(mandible.num_vertices - 2 * cols + i);
  }
  m.joint_regressor = condyle_midpoint_regressor(V, left, right);
  m.landmarks.push_back({"condyle_left", std::vector<std::string>(left.size(), "condyle_left"),
                         Eigen::MatrixX3i(left.size(), 3), Eigen::MatrixX3f(left.size(), 3)});
  for (std::size_t i = 0; i < left.size(); ++i) {
    m.landmarks.back().vertices.row(static_cast<Eigen::Index>(i)).setConstant(left[i]);
    m.landmarks.back().weights.row(static_cast<Eigen::Index>(i)) << 1, 0, 0;
  }
  m.posedirs.setZero(3 * V, kNumPoseFeatures);
  if (o.pose_correctives) {
    for (int v = 0; v < V; ++v)
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < kNumPoseFeatures; ++k)
          m.posedirs(3 * v + c, k) =
              static_cast<float>(0.5 * normal(rng)) * m.lbs_weights(v, kJawJoint);
    m.posedirs_learned = true;
  }
  return m;
}

}  // namespace sculptor
