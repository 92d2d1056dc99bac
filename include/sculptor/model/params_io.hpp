#pragma once
// Model parameters as JSON: one object or a list of objects (a batch) with optional keys
// shape, trait, expression (arrays; missing or short => zeros), global_rot, jaw_rot
// (axis-angle, rad), jaw_trans, transl (mm).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sculptor/model/evaluate.hpp"

namespace sculptor {

std::vector<ModelParams> params_from_json(const nlohmann::json& json, const std::string& context);
std::vector<ModelParams> read_params(const std::filesystem::path& path);
nlohmann::json params_to_json(const ModelParams& params);

}  // namespace sculptor
