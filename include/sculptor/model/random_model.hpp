#pragma once
// A random model with the layout and size of the official SCULPTOR release, for tests and
// benchmarks: smooth bases over three grid-shaped parts (mandible, maxilla, face).
#include <cstdint>

#include "sculptor/model/model.hpp"

namespace sculptor {

struct RandomModelOptions {
  // Grids per part (rows x cols vertices). Defaults give the official vertex counts:
  // 92x103 = 9476 mandible, 95x185 = 17575 maxilla, 102x105 = 10710 face.
  int mandible_rows = 92, mandible_cols = 103;
  int maxilla_rows = 95, maxilla_cols = 185;
  int face_rows = 102, face_cols = 105;
  int num_shape = 50;  // official: 50 shape components
  int num_trait = 10;  // official: 10 trait components
  int num_expression = 0;
  bool pose_correctives = true;
  std::uint64_t seed = 0;
};

SculptorModel make_random_model(const RandomModelOptions& options = {});

}  // namespace sculptor
