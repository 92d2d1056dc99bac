#pragma once
// Pictures the subcommands write beside their meshes.
#include <string>
#include <vector>

#include "sculptor/core/mesh.hpp"
#include "sculptor/model/model.hpp"
#include "sculptor/render/camera.hpp"
#include "sculptor/render/image.hpp"

namespace sculptor::cli {

// A head's part meshes (the model's part order): the bones opaque under a translucent face, or the
// bones alone when there is no face part.
Image head_picture(const SculptorModel& model, const std::vector<TriMesh>& parts, View view, int size);

}  // namespace sculptor::cli
