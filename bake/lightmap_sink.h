// The lightmap sink (section_sink.h): the footprints of sections and rays that end on a lightmap's
// receiver, splatted into its texels (lightmap.h), merged in task order.
#pragma once
#include "lightmap.h"
#include "section_sink.h"

namespace caustic::bake {

class LightmapSink final : public SectionSink {
 public:
  // `maps` are the bake's lightmaps (makeLightmaps), filled by merge; null for a task's copy.
  LightmapSink(const Scene& scene, const LightmapTargets& targets, std::vector<Lightmap>* maps)
      : scene_(scene), targets_(targets), maps_(maps) {}

  void add(const Section& section) override;
  void add(const RaySegment& segment) override;
  std::unique_ptr<SectionSink> emptyCopy() const override { return std::make_unique<LightmapSink>(scene_, targets_, nullptr); }
  void merge(SectionSink& task) override;

 private:
  const Scene& scene_;
  const LightmapTargets& targets_;
  std::vector<Lightmap>* maps_;
  LightmapSplats splats_;
};

}  // namespace caustic::bake
