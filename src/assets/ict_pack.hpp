#pragma once
// ICT-FaceKit's OBJ shapes packed into the one .npz that learning::read_ict_facekit reads.
#include <filesystem>

namespace sculptor::assets {

inline constexpr const char* kIctShapesFile = "ict_facekit_shapes.npz";

// Reads dir/generic_neutral_mesh.obj, dir/vertex_indices.json ("expressions": the order),
// dir/FaceXModel/identity000..099.obj and dir/FaceXModel/<expression>.obj; writes `out` with
// float32 `neutral` [V,3], `identity` [100,V,3], `expression` [53,V,3] (vertex positions as in
// the OBJ files, centimetres). Throws FormatError naming a file whose vertex count differs or
// that is a Git LFS pointer instead of the mesh.
void pack_ict_facekit_shapes(const std::filesystem::path& dir, const std::filesystem::path& out);

}  // namespace sculptor::assets
