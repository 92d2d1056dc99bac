#include "sculptor/anatomy/templates.hpp"

namespace sculptor::anatomy {

const char* to_string(TemplateKind kind) { return kind == TemplateKind::Real ? "real" : "procedural"; }

RealTemplates templates_of(const Subject& s) {
  RealTemplates t;
  t.face.mesh = s.face;
  t.face.skin_vertices = s.face.num_vertices();
  t.face.ibug68 = s.ibug68;
  t.face.facial = s.facial;
  t.mandible.mesh = s.mandible;
  t.maxilla.mesh = s.maxilla;
  for (const auto& l : s.skeletal) (l.part == Part::Mandible ? t.mandible : t.maxilla).skeletal.push_back(l);
  t.mandible.condyle_left = s.condyle_left;
  t.mandible.condyle_right = s.condyle_right;
  return t;
}

}  // namespace sculptor::anatomy
