#include "pictures.hpp"

#include "sculptor/core/geometry.hpp"
#include "sculptor/render/render.hpp"

namespace sculptor::cli {

Image head_picture(const SculptorModel& model, const std::vector<TriMesh>& parts, View view, int size) {
  std::vector<const TriMesh*> bones;
  const TriMesh* face = nullptr;
  for (std::size_t i = 0; i < parts.size() && i < model.parts.size(); ++i) {
    if (model.parts[i].name == "face") face = &parts[i];
    else bones.push_back(&parts[i]);
  }
  RenderOptions ro;
  ro.width = ro.height = size;
  ro.view = view;
  const TriMesh skull = concatenate(bones);
  std::vector<RenderItem> items;
  if (face) items = skull_face_overlay(skull, *face);
  else items.push_back({.mesh = skull, .name = "skull", .color = kBoneColor});
  return render(items, ro);
}

}  // namespace sculptor::cli
