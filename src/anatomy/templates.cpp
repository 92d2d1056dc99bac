#include "sculptor/anatomy/templates.hpp"

namespace sculptor::anatomy {

const char* to_string(TemplateKind kind) { return kind == TemplateKind::Real ? "real" : "procedural"; }

}  // namespace sculptor::anatomy
