#include "model_arg.hpp"

#include "sculptor/builtin/default_model.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor::cli {

SculptorModel load_model_or_default(const std::string& path) {
  if (path.empty() || path == "builtin") return builtin::load_default_model();
  if (path == "builtin:real") return builtin::load_default_model(anatomy::TemplateKind::Real);
  return load_model(path);
}

}  // namespace sculptor::cli
