#include "bake_report.h"

#include "light_paths.h"

#include "scene/atomic_write.h"
#include "scene/errors.h"
#include "scene/medium.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <utility>
#include <sstream>

namespace caustic::bake {

nlohmann::json statsToJson(const BakeStats& s) {
  nlohmann::json j;
  j["program_version"] = CAUSTICS_VERSION;
  j["vertex_rays"] = s.vertexRays;
  j["tile_rays"] = s.tileRays;
  j["edge_rays"] = s.edgeRays;
  j["quadrature_rays"] = s.quadratureRays;
  j["quadrature_sub_beams"] = s.quadratureSubBeams;
  j["faces"] = s.faces;
  j["beams"] = s.beams;
  j["coarse_beams"] = s.coarseBeams;
  j["sections"] = s.sections;
  j["weak_media_sections"] = s.weakMediaSections;
  j["voxel_samples"] = s.voxelSamples;
  j["degenerate_sections"] = s.degenerateSections;
  j["non_finite_samples"] = s.nonFiniteSamples;
  j["active_voxels"] = s.activeVoxels;
  j["narrow_band_voxels"] = s.bandVoxels;
  j["emitted_power_w"] = s.emittedPowerW;
  j["light_image_triangles"] = s.lightImageTriangles;
  j["coarse_triangles"] = s.coarseTriangles;
  j["leaves_per_level"] = s.leavesPerLevel;
  j["capped_leaves"] = s.cappedLeaves;
  j["tolerance"] = s.tolerance;
  j["tolerance_capped_leaves"] = s.toleranceCappedLeaves;
  j["tolerance_met"] = s.tolerance > 0.0 ? nlohmann::json(s.toleranceCappedLeaves == 0) : nlohmann::json(nullptr);
  j["incoherent_power_per_light_w"] = s.incoherentPowerPerLightW;
  j["beam_power_w"] = s.specularPowerW;
  j["track_length_power_w_m"] = s.trackLengthPowerWm;
  j["incoherent_power_w"] = s.incoherentPowerW;
  j["lost_power_w"] = s.lostPowerW;
  j["cut_beams"] = s.cutBeams;
  j["cut_power_w"] = s.cutPowerW;
  j["cutoff_flux_density_w_m2"] = s.cutoffFluxDensity;
  j["seconds"] = s.seconds;
  j["peak_rss_bytes"] = s.peakRssBytes;
  j["grid_bytes"] = s.gridBytes;
  j["voxel_size"] = s.voxelSize;
  j["light_image_resolution"] = s.lightImageResolution;
  j["light_image_max_level"] = s.lightImageMaxLevel;
  j["quality"] = s.quality;
  j["light_max_levels"] = s.lightMaxLevels;
  j["light_levels_asked"] = s.lightLevelsAsked;
  j["light_image_level_reached"] = s.leavesPerLevel.empty() ? 0 : int(s.leavesPerLevel.size()) - 1;
  j["grid_bounds"] = {{"min", {s.gridBounds.min.x(), s.gridBounds.min.y(), s.gridBounds.min.z()}},
                      {"max", {s.gridBounds.max.x(), s.gridBounds.max.y(), s.gridBounds.max.z()}}};
  j["beams_per_second"] = s.seconds > 0 ? double(s.beams) / s.seconds : 0.0;
  j["voxel_samples_per_second"] = s.seconds > 0 ? double(s.voxelSamples) / s.seconds : 0.0;
  if (s.frameReuse.tiles > 0 || !s.frameReuse.fullReason.empty())  // a frame of an incremental sequence
    j["frame_reuse"] = {{"tiles", s.frameReuse.tiles},
                        {"traced_tiles", s.frameReuse.tracedTiles},
                        {"changed_shapes", s.frameReuse.changedShapes},
                        {"full_bake_reason", s.frameReuse.fullReason.empty() ? nlohmann::json(nullptr)
                                                                              : nlohmann::json(s.frameReuse.fullReason)}};
  return j;
}

void checkFinitePower(const Scene& scene, const BakeStats& s) {
  const std::pair<const char*, double> sums[] = {{"emitted power", s.emittedPowerW},
                                                 {"beam power", s.specularPowerW},
                                                 {"track-length power", s.trackLengthPowerWm},
                                                 {"incoherent power", s.incoherentPowerW},
                                                 {"lost power", s.lostPowerW},
                                                 {"cut power", s.cutPowerW}};
  for (const auto& [name, value] : sums) {
    if (std::isfinite(value)) continue;
    std::ostringstream msg;
    msg.precision(6);
    msg << scene.sourcePath << ": the bake's " << name << " is " << value << " (" << s.emittedPowerW
        << " W emitted): a light or a material gives non-finite values (an index of refraction at a pole of its "
           "dispersion, an intensity that overflows); nothing was written";
    throw InputError(msg.str());
  }
}

std::string formatSummary(const BakeStats& s, uint64_t fileBytes) {
  char buf[1024];
  std::snprintf(buf, sizeof buf,
                "beams %llu, sections %llu, vertex rays %llu, active voxels %llu\n"
                "beam power %.4g W of %.4g W emitted; on incoherent light-image triangles %.4g W, of it lost %.4g W\n"
                "time %.2f s, peak memory %.1f MiB, file %.1f MiB\n",
                (unsigned long long)s.beams, (unsigned long long)s.sections,
                (unsigned long long)s.vertexRays, (unsigned long long)s.activeVoxels, s.specularPowerW,
                s.emittedPowerW, s.incoherentPowerW, s.lostPowerW, s.seconds, s.peakRssBytes / 1048576.0,
                fileBytes / 1048576.0);
  std::string out = buf;
  // What the bake was asked for and what it reached (issue 30: nothing said why a default bake
  // looked faceted).
  const int reached = s.leavesPerLevel.empty() ? 0 : int(s.leavesPerLevel.size()) - 1;
  if (s.quality == "fixed" || s.lightMaxLevels.empty()) {
    std::snprintf(buf, sizeof buf, "voxel size %.4g, light image %d + %d levels (finest leaves at level %d)%s\n", s.voxelSize,
                  s.lightImageResolution, s.lightImageMaxLevel, reached,
                  s.lightImageMaxLevel == 0
                      ? ": no refinement (raise bake.light_image_max_level, or --quality default, for sharper caustics)"
                      : "");
    out += buf;
  } else {
    auto list = [](const std::vector<int>& levels) {
      std::string t;
      for (size_t l = 0; l < levels.size(); ++l) t += (l ? ", " : "") + std::to_string(levels[l]);
      return t;
    };
    std::snprintf(buf, sizeof buf,
                  "voxel size %.4g, light image %d + %s levels (per light; quality %s: finest cells at most %s "
                  "wide at the specular shapes; finest leaves at level %d)\n",
                  s.voxelSize, s.lightImageResolution, list(s.lightMaxLevels).c_str(), s.quality.c_str(),
                  s.quality == "draft" ? "2 voxels" : s.quality == "final" ? "1/4 voxel" : "1 voxel", reached);
    out += buf;
    if (s.lightMaxLevels != s.lightLevelsAsked)
      out += "light image levels lowered from " + list(s.lightLevelsAsked) +
             " to fit bake.memory_limit_gib (the light-image estimate is an upper bound; raise the limit for the levels asked)\n";
  }
  if (s.tolerance > 0.0) {
    if (s.toleranceCappedLeaves == 0)
      std::snprintf(buf, sizeof buf, "tolerance %.4g: met (the flux models agree within it at every receiver)\n", s.tolerance);
    else
      std::snprintf(buf, sizeof buf,
                    "tolerance %.4g: NOT met: the maximum level was reached with %llu light-image cells still beyond it "
                    "(raise bake.light_image_max_level)\n",
                    s.tolerance, (unsigned long long)s.toleranceCappedLeaves);
    out += buf;
  }
  if (s.edgeRays) out += "edge refinement: " + std::to_string(s.edgeRays) + " extra rays\n";
  if (s.quadratureRays)
    out += "beam power integration: " + std::to_string(s.quadratureRays) + " extra rays, " +
           std::to_string(s.quadratureSubBeams) + " sub-beams\n";
  if (s.coarseBeams)
    out += "weak branches: " + std::to_string(s.coarseBeams) + " of the beams over " +
           std::to_string(s.coarseTriangles) + " coarse light-image triangles\n";
  if (s.weakMediaSections)
    out += "weak sections in media: " + std::to_string(s.weakMediaSections) + " of the sections on the coarse grid\n";
  if (s.cutoffFluxDensity > 0.0) {
    std::snprintf(buf, sizeof buf, "flux cutoff %.4g W/m^2: %llu beams cut short, carrying %.4g W\n", s.cutoffFluxDensity,
                  (unsigned long long)s.cutBeams, s.cutPowerW);
    out += buf;
  }
  if (const FrameReuse& r = s.frameReuse; r.tiles > 0 || !r.fullReason.empty()) {
    if (r.fullReason.empty())
      std::snprintf(buf, sizeof buf,
                    "incremental: %llu of %llu light-image tiles traced again (%llu shape%s changed since the previous "
                    "frame), the others' deposits reused\n",
                    (unsigned long long)r.tracedTiles, (unsigned long long)r.tiles, (unsigned long long)r.changedShapes,
                    r.changedShapes == 1 ? "" : "s");
    else
      std::snprintf(buf, sizeof buf, "incremental: baked in full (%s)\n", r.fullReason.c_str());
    out += buf;
  }
  if (s.degenerateSections || s.nonFiniteSamples)
    out += "skipped: " + std::to_string(s.degenerateSections) + " degenerate sections, " +
           std::to_string(s.nonFiniteSamples) + " non-finite samples\n";
  return out;
}

void writeJsonFile(const nlohmann::json& json, StagedOutput& out) {
  const std::string text = json.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  out.writeStream([&](std::ostream& os) { os.write(text.data(), std::streamsize(text.size())); });
}

void writeJsonFile(const nlohmann::json& json, const std::string& path) {
  StagedOutput out(path, "statistics");
  writeJsonFile(json, out);
  out.commit();
}

}  // namespace caustic::bake

namespace caustic::bake {
namespace {

std::string showBounds(const Bounds& b) {
  std::ostringstream s;
  s.precision(4);
  s << "(" << b.min.x() << ", " << b.min.y() << ", " << b.min.z() << ") - (" << b.max.x() << ", " << b.max.y() << ", "
    << b.max.z() << ")";
  return s.str();
}

bool overlap(const Bounds& a, const Bounds& b) {
  for (int k = 0; k < 3; ++k)
    if (a.max[k] < b.min[k] || b.max[k] < a.min[k]) return false;
  return true;
}

std::string formatNumber(double v) {
  std::ostringstream out;
  out.precision(3);
  out << v;
  return out.str();
}

// Issue 31: the air's medium so dense that every path from a light falls below the tracer's
// throughput floor (PathTraceSettings::minThroughput) before it reaches a mirror or glass. The
// optical depth is taken along the straight line from each point or spot light to the nearest
// point of each specular shape's bounding box, in the band that attenuates least; "" when some
// light reaches some specular shape through less than the floor's depth (or the air is clear).
std::string opaqueAirReason(const Scene& scene) {
  if (scene.sceneMedium < 0) return "";
  const MediumProperties air = regionMedium(scene, -1);
  const Rgb sigma = air.extinction();
  const double leastSigma = std::min({sigma.r(), sigma.g(), sigma.b()});
  if (!(leastSigma > 0.0)) return "";
  const double floorDepth = -std::log(PathTraceSettings{}.minThroughput);
  double least = std::numeric_limits<double>::infinity();
  std::string which;
  for (const Light& light : scene.lights) {
    if (light.isDirectional()) return "";  // a sun's path through the air is not one segment
    for (size_t s = 0; s < scene.shapes.size(); ++s) {
      if (!startsBeams(scene, int(s))) continue;
      const Bounds b = worldBounds(scene.shapes[s]);
      Vec3 nearest = light.position;
      for (int a = 0; a < 3; ++a) nearest[a] = std::clamp(nearest[a], b.min[a], b.max[a]);
      const double length = (nearest - light.position).length();
      const double depth = length > 0.0 ? leastSigma * air.depth(light.position, (nearest - light.position) / length, length) : 0.0;
      if (depth < least) {
        least = depth;
        which = "light '" + light.name + "' to '" + scene.shapes[s].name + "', " + formatNumber(length) + " scene units";
      }
    }
  }
  if (!(least > floorDepth)) return "";
  const Medium& m = scene.media[size_t(scene.sceneMedium)];
  return "the medium '" + m.name + "' that fills the air is opaque to the lights: the least optical depth from a light "
         "to a mirror or glass shape is " + formatNumber(least) + " (" + which + "), so every path falls below the "
         "throughput floor of " + formatNumber(PathTraceSettings{}.minThroughput) + " (optical depth " +
         formatNumber(floorDepth) + ") before its first specular event; lower the medium's sigma_a and sigma_s " +
         "(/media) or bring the lights closer";
}

}  // namespace

std::string emptyGridReason(const Scene& scene, const BakeStats& stats) {
  if (stats.activeVoxels > 0) return "";
  bool specular = false, diffuse = false, interfaces = false;
  for (size_t s = 0; s < scene.shapes.size(); ++s) {
    if (startsBeams(scene, int(s))) specular = true;
    else if (scene.materialOf(int(s)).isSpecular()) interfaces = true;
    else diffuse = true;
  }
  const BakeSettings& b = scene.bake;
  if (scene.lights.empty()) return "the scene has no light (/lights)";
  if (!specular && interfaces)
    return "the scene's only specular shapes are index-matched boundaries (\"interface\"): crossing one is no "
           "specular event, so the light in the media they bound is direct light, which the renderer adds itself "
           "(set bake.store_direct_light_in_media to store it in the grids)";
  if (!specular)
    return "the scene has no mirror or dielectric shape: caustics are the light such a shape reflects or refracts "
           "(direct light is the renderer's job)";
  if (!b.autoBounds && !overlap(b.bounds, scene.geometryBounds()))
    return "bake.bounds " + showBounds(b.bounds) + " do not meet the scene's shapes, which lie in " +
           showBounds(scene.geometryBounds());
  if (stats.beams == 0)
    if (const std::string why = opaqueAirReason(scene); !why.empty()) return why;
  if (b.narrowBandVoxels > 0.0 && stats.bandVoxels == 0)
    return std::string(diffuse ? "no diffuse surface lies inside the grid bounds"
                               : "the scene has no diffuse surface to receive the caustics") +
           ": with bake.narrow_band_voxels " + std::to_string(b.narrowBandVoxels) +
           " only voxels near a diffuse receiver are stored (set it to 0 to store the whole volume)";
  if (stats.beams == 0)
    return "no light beam reached a specular shape inside the grid bounds (the lights may not see the mirrors and "
           "glass, or bake.bounds lie away from where the beams go)";
  return "the " + std::to_string(stats.beams) + " beams deposited nothing inside the grid bounds " +
         showBounds(stats.gridBounds);
}

}  // namespace caustic::bake
