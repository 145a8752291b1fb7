#include "render/caustics_match.h"

#include "scene/scene_hash.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace caustic::render {
namespace {

std::string show(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}
std::string show(const Vec3& v) { return "(" + show(v.x()) + ", " + show(v.y()) + ", " + show(v.z()) + ")"; }

bool close(double a, double b, double scale) { return std::abs(a - b) <= kMetadataRelativeTolerance * scale; }

}  // namespace

std::vector<std::string> causticsMismatches(const openvdb::MetaMap& meta, const std::string& path, const Scene& scene) {
  std::vector<std::string> out;
  const std::string sceneName = scene.sourcePath.empty() ? std::string("the scene") : scene.sourcePath;
  std::string bakedFrom;
  if (auto m = meta.getMetadata<openvdb::StringMetadata>("caustic_scene")) bakedFrom = " (baked from " + m->value() + ")";
  // Where the bake settings were not the scene file's own (a glTF scene's, derived from its size,
  // or given on caustic-bake's command line: caustic_bake_settings), the scene says nothing about
  // the voxel size and bounds: only the hash counts.
  const auto source = meta.getMetadata<openvdb::StringMetadata>("caustic_bake_settings");
  const bool compareSettings = scene.bakeSettingsFromScene && (!source || source->value() == "scene");
  if (auto m = compareSettings ? meta.getMetadata<openvdb::DoubleMetadata>("caustic_voxel_size") : nullptr) {
    const double h = scene.bake.voxelSize;
    if (!close(m->value(), h, std::max(std::abs(h), std::abs(m->value()))))
      out.push_back("caustic_voxel_size is " + show(m->value()) + " in " + path + bakedFrom + ", but /bake/voxel_size is " +
                    show(h) + " in " + sceneName);
  }
  if (auto m = compareSettings ? meta.getMetadata<openvdb::BoolMetadata>("caustic_bounds_auto") : nullptr) {
    if (m->value() != scene.bake.autoBounds) {
      out.push_back(std::string("caustic_bounds_auto is ") + (m->value() ? "true" : "false") + " in " + path + bakedFrom +
                    ", but /bake/bounds is " + (scene.bake.autoBounds ? "automatic" : "given") + " in " + sceneName);
    } else if (!m->value()) {
      auto lo = meta.getMetadata<openvdb::Vec3DMetadata>("caustic_bounds_min");
      auto hi = meta.getMetadata<openvdb::Vec3DMetadata>("caustic_bounds_max");
      if (lo && hi) {
        const Bounds& b = scene.bake.bounds;
        const double scale = std::max((b.max - b.min).length(), (hi->value() - lo->value()).length());
        bool same = true;
        for (int a = 0; a < 3; ++a)
          same = same && close(lo->value()[a], b.min[a], scale) && close(hi->value()[a], b.max[a], scale);
        if (!same)
          out.push_back("caustic_bounds_min/max are " + show(Vec3(lo->value())) + " - " + show(Vec3(hi->value())) + " in " +
                        path + bakedFrom + ", but /bake/bounds is " + show(b.min) + " - " + show(b.max) + " in " + sceneName);
      }
    }
  }
  if (auto m = meta.getMetadata<openvdb::StringMetadata>("caustic_scene_hash")) {
    const std::string hash = sceneContentHash(scene);
    if (m->value() != hash)
      out.push_back("caustic_scene_hash is " + m->value() + " in " + path + bakedFrom + ", but " + sceneName +
                    " hashes to " + hash + " (its lights, materials or shapes differ)");
  }
  return out;
}

}  // namespace caustic::render
