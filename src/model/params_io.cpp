#include "sculptor/model/params_io.hpp"

#include <cmath>
#include <set>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor {
namespace {

Eigen::VectorXf numbers(const nlohmann::json& v, const std::string& where, int fixed_size) {
  SCULPTOR_CHECK(v.is_array(), FormatError, "{}: expected an array of numbers, found {}", where,
                 v.type_name());
  SCULPTOR_CHECK(fixed_size < 0 || static_cast<int>(v.size()) == fixed_size, FormatError,
                 "{}: has {} values, expected {}", where, v.size(), fixed_size);
  Eigen::VectorXf out(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) {
    SCULPTOR_CHECK(v[i].is_number(), FormatError, "{}[{}]: expected a number, found {}", where, i,
                   v[i].type_name());
    const double x = v[i].get<double>();
    SCULPTOR_CHECK(std::isfinite(x), FormatError, "{}[{}]: is not finite", where, i);
    out(static_cast<Eigen::Index>(i)) = static_cast<float>(x);
  }
  return out;
}

ModelParams one(const nlohmann::json& obj, const std::string& where) {
  SCULPTOR_CHECK(obj.is_object(), FormatError, "{}: expected an object, found {}", where,
                 obj.type_name());
  static const std::set<std::string> known = {"shape",   "trait",     "expression", "global_rot",
                                              "jaw_rot", "jaw_trans", "transl"};
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    SCULPTOR_CHECK(known.count(it.key()), FormatError,
                   "{}: unknown key '{}', expected one of shape, trait, expression, global_rot, "
                   "jaw_rot, jaw_trans, transl",
                   where, it.key());
  }
  ModelParams p;
  auto vec = [&](const char* key, int n) -> Eigen::VectorXf {
    return obj.contains(key) ? numbers(obj[key], where + "." + key, n) : Eigen::VectorXf();
  };
  p.shape = vec("shape", -1);
  p.trait = vec("trait", -1);
  p.expression = vec("expression", -1);
  if (obj.contains("global_rot")) p.global_rot = vec("global_rot", 3);
  if (obj.contains("jaw_rot")) p.jaw_rot = vec("jaw_rot", 3);
  if (obj.contains("jaw_trans")) p.jaw_trans = vec("jaw_trans", 3);
  if (obj.contains("transl")) p.transl = vec("transl", 3);
  return p;
}

}  // namespace

std::vector<ModelParams> params_from_json(const nlohmann::json& json, const std::string& context) {
  std::vector<ModelParams> out;
  if (json.is_array()) {
    for (std::size_t i = 0; i < json.size(); ++i)
      out.push_back(one(json[i], fmt::format("{}: [{}]", context, i)));
  } else {
    out.push_back(one(json, context));
  }
  return out;
}

std::vector<ModelParams> read_params(const std::filesystem::path& path) {
  const std::string text = read_file_bytes(path, std::uint64_t{1} << 30);
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  SCULPTOR_CHECK(!json.is_discarded(), FormatError, "{}: not valid JSON", path.string());
  return params_from_json(json, path.string());
}

nlohmann::json params_to_json(const ModelParams& p) {
  auto arr = [](const auto& v) { return std::vector<float>(v.data(), v.data() + v.size()); };
  return {{"shape", arr(p.shape)},           {"trait", arr(p.trait)},
          {"expression", arr(p.expression)}, {"global_rot", arr(p.global_rot)},
          {"jaw_rot", arr(p.jaw_rot)},       {"jaw_trans", arr(p.jaw_trans)},
          {"transl", arr(p.transl)}};
}

}  // namespace sculptor
