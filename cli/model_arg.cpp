#include "model_arg.hpp"

#include "sculptor/learning/population_model.hpp"
#include "sculptor/model/model_io.hpp"

namespace sculptor::cli {

SculptorModel load_model_or_default(const std::string& path) {
  return path.empty() ? learning::load_default_model() : load_model(path);
}

}  // namespace sculptor::cli
