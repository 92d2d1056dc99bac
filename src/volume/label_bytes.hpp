#pragma once
// CtLabel values as the bytes of a label volume, for the voxel loops of the CT segmentation.
#include <cstdint>

#include "sculptor/volume/segment.hpp"

namespace sculptor::volume::detail {

inline constexpr std::uint8_t kMax = static_cast<std::uint8_t>(CtLabel::Maxilla);
inline constexpr std::uint8_t kMand = static_cast<std::uint8_t>(CtLabel::Mandible);
inline constexpr std::uint8_t kRemoved = static_cast<std::uint8_t>(CtLabel::Removed);
inline constexpr std::uint8_t kCranium = static_cast<std::uint8_t>(CtLabel::Cranium);

}  // namespace sculptor::volume::detail
