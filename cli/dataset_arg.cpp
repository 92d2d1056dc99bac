#include "dataset_arg.hpp"

#include <sstream>
#include <vector>

#include "sculptor/core/error.hpp"

namespace sculptor::cli {

learning::RegisteredDataset load_dataset_arg(const std::string& arg) {
  const std::string prefix = "synthetic:";
  if (arg.rfind(prefix, 0) != 0) return learning::load_dataset(arg);
  std::vector<std::string> fields;
  std::stringstream ss(arg.substr(prefix.size()));
  for (std::string f; std::getline(ss, f, ':');) fields.push_back(f);
  learning::SyntheticDatasetOptions o;
  try {
    SCULPTOR_CHECK(!fields.empty(), InvalidArgument, "");
    o.num_subjects = std::stoi(fields[0]);
    for (std::size_t i = 1; i < fields.size(); ++i) {
      if (fields[i] == "coarse") o.resolution = anatomy::AnatomyResolution::coarse();
      else o.seed = std::stoull(fields[i]);
    }
  } catch (const std::exception&) {
    throw InvalidArgument(fmt::format(
        "dataset '{}': expected synthetic:N[:coarse][:SEED], e.g. synthetic:84:coarse", arg));
  }
  return learning::synthetic_dataset(o);
}

}  // namespace sculptor::cli
