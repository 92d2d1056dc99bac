#pragma once
// Colour maps for per-vertex scalars (heat maps of errors, distances, lipo levels).
#include <Eigen/Core>
#include <string>
#include <string_view>

namespace sculptor {

enum class Colormap {
  Viridis,       // perceptually uniform, for magnitudes (>= 0): distances, RMSE
  BlueWhiteRed,  // diverging, for signed values: blue < 0 (white at the centre) < red
};

// Colour (RGB in [0, 1]) at t in [0, 1]: 0 is the map's first colour, 1 its last. t outside
// [0, 1] saturates to the end colours (a heat map shows its range in the legend); NaN throws
// InvalidArgument.
Eigen::Vector3d colormap_color(Colormap map, double t);

// "viridis" | "blue-white-red" (also "bwr", "diverging"); throws InvalidArgument otherwise.
Colormap parse_colormap(std::string_view name);
std::string to_string(Colormap map);

// The value range a map spans. Both finite, lo < hi.
struct ScalarRange {
  double lo = 0.0;
  double hi = 1.0;
};

// t = (value - lo) / (hi - lo).
double normalized_scalar(double value, const ScalarRange& range);

// A range that covers `values` for `map`: [min, max] for Viridis; symmetric [-m, m] with
// m = max |value| for BlueWhiteRed so that zero is white. Widens a constant set to a range
// of positive width. Throws InvalidArgument for an empty or non-finite set.
ScalarRange scalar_range_of(const Eigen::VectorXd& values, Colormap map);

}  // namespace sculptor
