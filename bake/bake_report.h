// Human-readable summary and JSON form of the bake statistics (--stats FILE.json).
#pragma once
#include "baker.h"

#include <nlohmann/json.hpp>
#include <string>

namespace caustic::bake {

nlohmann::json statsToJson(const BakeStats& stats);
std::string formatSummary(const BakeStats& stats, uint64_t fileBytes);
// Writes `json` to `path` through a temporary file; throws OutputError.
void writeJsonFile(const nlohmann::json& json, const std::string& path);

}  // namespace caustic::bake
