#include "dataset_arg.hpp"

#include <sstream>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/templates/real_templates.hpp"

namespace sculptor::cli {

std::shared_ptr<const anatomy::RealTemplates> real_templates_or_throw(const std::string& what) {
  const auto root = templates::find_data_root();
  SCULPTOR_CHECK(!root.empty(), InvalidArgument,
                 "{}: the real templates need the public data (ict-facekit/ and skull/artisynth/dynjaw/) in "
                 "$SCULPTOR_DATA_DIR or ../shared/data (see ../shared/data/README.md for where to get them)",
                 what);
  return templates::load_or_build_real_templates(root);
}

learning::RegisteredDataset load_dataset_arg(const std::string& arg) {
  const std::string prefix = "synthetic:";
  if (arg.rfind(prefix, 0) != 0) return learning::load_dataset(arg);
  std::vector<std::string> fields;
  std::stringstream ss(arg.substr(prefix.size()));
  for (std::string f; std::getline(ss, f, ':');) fields.push_back(f);
  learning::SyntheticDatasetOptions o;
  bool real = false;
  try {
    SCULPTOR_CHECK(!fields.empty(), InvalidArgument, "");
    o.num_subjects = std::stoi(fields[0]);
    for (std::size_t i = 1; i < fields.size(); ++i) {
      if (fields[i] == "coarse") o.resolution = anatomy::AnatomyResolution::coarse();
      else if (fields[i] == "real") real = true;
      else if (fields[i].rfind("nonneutral=", 0) == 0) o.nonneutral_fraction = std::stod(fields[i].substr(11));
      else if (fields[i].rfind("jawopen=", 0) == 0) o.jaw_open_fraction = std::stod(fields[i].substr(8));
      else o.seed = std::stoull(fields[i]);
    }
  } catch (const std::exception&) {
    throw InvalidArgument(fmt::format(
        "dataset '{}': expected synthetic:N[:coarse|:real][:SEED][:nonneutral=F][:jawopen=F], e.g. "
        "synthetic:84:coarse",
        arg));
  }
  SCULPTOR_CHECK(o.nonneutral_fraction >= 0 && o.nonneutral_fraction <= 1, InvalidArgument,
                 "dataset '{}': nonneutral={}: expected a fraction 0..1", arg, o.nonneutral_fraction);
  SCULPTOR_CHECK(o.jaw_open_fraction >= 0 && o.jaw_open_fraction <= 1, InvalidArgument,
                 "dataset '{}': jawopen={}: expected a fraction 0..1", arg, o.jaw_open_fraction);
  if (real) o.templates = real_templates_or_throw(fmt::format("dataset '{}'", arg));
  return learning::synthetic_dataset(o);
}

}  // namespace sculptor::cli
