#include "bake_outputs.h"

#include "bake_report.h"
#include "light_image_picture.h"
#include "nanovdb_io.h"
#include "shard_file.h"
#include "vdb_io.h"


namespace caustic::bake {

BakeOutputs::BakeOutputs(const BakeCommandLine& command, size_t lights, std::vector<PlannedOutput>& planned,
                         const std::vector<std::string>& inputs)
    : vdb_(command.outPath, command.options.shard ? "shard sums" : "caustics grids"), nanovdbOptions_(command.nanovdb) {
  if (!command.statsPath.empty()) stats_ = std::make_unique<StagedOutput>(command.statsPath, "statistics");
  if (!command.nanovdbPath.empty()) nanovdb_ = std::make_unique<StagedOutput>(command.nanovdbPath, "NanoVDB grids");
  for (const LightmapRequest& r : command.options.lightmaps)
    lightmaps_.push_back(std::make_unique<StagedOutput>(r.path, "lightmap of " + r.receiver));
  if (command.picturePath.empty()) return;
  if (lights == 1) {
    pictures_.push_back(std::make_unique<StagedOutput>(command.picturePath, "light-image picture"));
    return;
  }
  for (size_t l = 0; l < lights; ++l) {
    const std::string path = lightPicturePath(command.picturePath, l);
    planned.push_back({"--light-image (light " + std::to_string(l) + ")", path});
    pictures_.push_back(std::make_unique<StagedOutput>(path, "light-image picture"));
  }
  checkOutputPaths(planned, inputs);
}

void BakeOutputs::write(const BakeResult& result, const Scene& scene) {
  for (size_t l = 0; l < pictures_.size() && l < result.lightImagePictures.size(); ++l) {
    writeLightImagePicture(result.lightImagePictures[l], *pictures_[l]);  // read back
  }
  if (result.shard)
    writeShardVdb(result, scene, vdb_);
  else
    writeCausticsVdb(result, scene, vdb_);  // checks the grids are finite first
  if (nanovdb_) writeNanoVdb(*nanovdb_, describedCausticGrids(result), nanovdbOptions_);
  if (stats_) writeJsonFile(statsToJson(result.stats), *stats_);
  for (size_t m = 0; m < lightmaps_.size(); ++m) {
    writeLightmapExr(result.lightmaps[m], *lightmaps_[m]);  // read back
  }
}

std::vector<std::string> BakeOutputs::paths() const {
  std::vector<std::string> all{vdb_.path()};
  for (const StagedOutput* o : {stats_.get(), nanovdb_.get()})
    if (o) all.push_back(o->path());
  for (const auto* list : {&lightmaps_, &pictures_})
    for (const auto& o : *list) all.push_back(o->path());
  return all;
}

void BakeOutputs::commit() {
  std::vector<StagedOutput*> staged{&vdb_, stats_.get(), nanovdb_.get()};
  for (auto& lightmap : lightmaps_) staged.push_back(lightmap.get());
  for (auto& picture : pictures_) staged.push_back(picture.get());
  commitAll(staged);
}

}  // namespace caustic::bake
