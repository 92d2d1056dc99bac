#pragma once
// The model as a rigged glTF head (docs/gltf.md): one skinned mesh (a primitive per part) over
// the model's two joints, root and jaw (the condyle midpoint, J(beta, gamma) at the exported
// shape), with the model's LBS weights W, and morph targets for the leading shape components
// (Shape000...), the trait components (Trait000...), the expressions (Exp000..., with the
// model's expression names where it has them) and the 9 pose correctives of the jaw
// (Pose00...Pose22: the entries of R_jaw - I, row-major, as the FLAME Blender add-on's Pose*
// keys). The file opens in the pose and shape of the parameters: the mesh's default weights are
// the coefficients, the joints' node transforms the pose, so that glTF's skinning of the file
// as loaded is the model's forward pass at those parameters (paper eq. (2)).
#include <filesystem>
#include <string>

#include "sculptor/io/mesh_io.hpp"
#include "sculptor/model/evaluate.hpp"
#include "sculptor/model/model.hpp"

namespace sculptor {

struct RigExportOptions {
  // Components written as morph targets; a count above the model's means all of them, -1 too.
  // Each target costs up to 12 bytes per vertex (about 0.45 MB on the built-in model).
  int num_shape = 10;       // the leading shape components (the FLAME add-on shows 10 by default)
  int num_trait = -1;       // all: the model's trait components are few (10 in the paper)
  int num_expression = -1;  // all (ICT-FaceKit's 53 on the real templates; 0 on the built-in)
  bool pose_correctives = true;  // the 9 Pose targets
  std::string face_texture_png;  // PNG bytes of A(alpha): the face is textured (needs the UV)
  void validate() const;
};

// Morph target names: Shape000, Trait000, Exp000 (Exp000_<name> with a name), Pose00..Pose22.
std::string shape_target_name(int k);
std::string trait_target_name(int k);
std::string expression_target_name(int k, const std::string& name = {});
std::string pose_target_name(int row, int col);

// The rig as GLB parts, joints and extras (write_rigged_glb writes it). Throws InvalidArgument
// for parameters the model cannot take (over-long, non-finite) or a texture without a UV layout.
io::GlbSkinnedMesh rigged_head(const SculptorModel& model, const ModelParams& params,
                               const RigExportOptions& options = {});
// Writes rigged_head as a GLB (creating the parent folder), atomically.
void write_rigged_glb(const std::filesystem::path& path, const SculptorModel& model,
                      const ModelParams& params, const RigExportOptions& options = {});

}  // namespace sculptor
