// Human-readable summary and JSON form of the bake statistics (--stats FILE.json).
#pragma once
#include "baker.h"

#include "scene/atomic_write.h"

#include <nlohmann/json.hpp>
#include <string>

namespace caustic::bake {

nlohmann::json statsToJson(const BakeStats& stats);
std::string formatSummary(const BakeStats& stats, uint64_t fileBytes);
// Why the grids of a bake are empty, in words for a warning ("" when they are not): no light, no
// specular shape, bounds away from the shapes, no receiver in the narrow band, or no beam.
std::string emptyGridReason(const Scene& scene, const BakeStats& stats);
// A bake whose power sums are not finite (a NaN or an infinity from a material or a light: an
// index of refraction at a pole, an overflowing intensity) is refused, never written with a
// skip: InputError "SCENE: the bake's beam power is NaN W ...; nothing was written".
void checkFinitePower(const Scene& scene, const BakeStats& stats);
// Writes `json` to `path` through a checked temporary file renamed into place; throws OutputError.
void writeJsonFile(const nlohmann::json& json, const std::string& path);
// Writes `json` into the temporary file of `out` (not committed); throws OutputError.
void writeJsonFile(const nlohmann::json& json, StagedOutput& out);

}  // namespace caustic::bake
