#include "model_arg.hpp"

#include "sculptor/builtin/default_model.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor::cli {

SculptorModel load_model_or_default(const std::string& path) {
  return path.empty() ? builtin::load_default_model() : load_model(path);
}

}  // namespace sculptor::cli
