// caustic-photons: the photon baseline of the benchmark (bench/photon_tracer.h). Traces photons
// from the point lights of a scene through its mirrors and dielectrics and writes the same grids
// as caustic-bake, by track-length deposition. Parses options, calls the library, and is the only
// place that catches exceptions.
#include "photon_tracer.h"

#include "bake/bake_report.h"
#include "bake/baker.h"
#include "bake/vdb_io.h"

#include "scene/atomic_write.h"
#include "scene/cli_main.h"
#include "scene/errors.h"
#include "scene/scene_json.h"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

int main(int argc, char** argv) {
  CLI::App app{
      "caustic-photons: the photon baseline of tools/bench. Emits photons from the point lights of\n"
      "SCENE.json toward its specular objects (scrambled Sobol points), follows them through perfect\n"
      "reflections and refractions (Russian roulette at dielectrics) and deposits their power by\n"
      "track length into the same box-filtered sparse grids as caustic-bake (fluence, RGB fluence,\n"
      "flux vector, W/m^2)."};
  std::string scenePath, outPath, statsPath;
  caustic::bench::PhotonOptions options;
  bool quiet = false;
  app.add_option("scene", scenePath, "scene description (JSON)")->required();
  app.add_option("-o,--output", outPath, "output .vdb file")->required();
  app.add_option("--photons", options.photonCount, "photons over all lights (1 to 2^32)")
      ->required()
      ->check(CLI::Range(uint64_t(1), caustic::bench::kMaxPhotons));
  app.add_option("--seed", options.seed, "seed of the scrambling and the Russian roulette (default 1)");
  app.add_option("--threads", options.threads, "worker threads (0: all cores); the result does not depend on it")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--stats", statsPath, "also write statistics (photons, seconds, peak memory) as JSON to this file");
  app.add_flag("-q,--quiet", quiet, "no summary on stderr");
  if (const int status = caustic::parseCommandLine(app, argc, argv, "caustic-photons"); status >= 0) return status;

  return caustic::runReportingErrors("caustic-photons", [&]() -> int {
    // Every output path is checked before any work; both outputs are staged and renamed together.
    std::vector<caustic::PlannedOutput> outputs{{"-o", outPath}};
    if (!statsPath.empty()) outputs.push_back({"--stats", statsPath});
    caustic::checkOutputPaths(outputs, {scenePath});
    const caustic::Scene scene = caustic::loadScene(scenePath);
    const caustic::RayTracer tracer(scene);
    caustic::bench::PhotonStats ps;
    auto result = caustic::bench::bakePhotons(scene, tracer, options, &ps);
    for (openvdb::GridBase* g : {static_cast<openvdb::GridBase*>(result.fluence.get()),
                                 static_cast<openvdb::GridBase*>(result.fluenceRgb.get()),
                                 static_cast<openvdb::GridBase*>(result.flux.get())}) {
      g->insertMeta("caustic_estimator", openvdb::StringMetadata("photons, track length"));
      g->insertMeta("caustic_photons", openvdb::Int64Metadata(int64_t(ps.photons)));
      g->insertMeta("caustic_photon_seed", openvdb::Int64Metadata(int64_t(options.seed)));
    }
    caustic::StagedOutput vdb(outPath, "caustics grids");
    std::unique_ptr<caustic::StagedOutput> stats;
    caustic::bake::writeCausticsVdb(result, scene, vdb);
    const auto& s = result.stats;
    if (!statsPath.empty()) {
      nlohmann::json j;
      j["program_version"] = CAUSTICS_VERSION;
      j["estimator"] = "photons";
      j["photons"] = ps.photons;
      j["specular_photons"] = ps.specularPhotons;
      j["segments"] = ps.segments;
      j["blocks"] = ps.blocks;
      j["seed"] = options.seed;
      j["emission_solid_angle_sr"] = ps.emittedSolidAngleSr;
      j["voxel_samples"] = s.voxelSamples;
      j["active_voxels"] = s.activeVoxels;
      j["narrow_band_voxels"] = s.bandVoxels;
      j["emitted_power_w"] = s.emittedPowerW;
      j["specular_power_w"] = s.specularPowerW;
      j["seconds"] = s.seconds;
      j["peak_rss_bytes"] = s.peakRssBytes;
      j["voxel_size"] = s.voxelSize;
      j["grid_bounds"] = {{"min", {s.gridBounds.min.x(), s.gridBounds.min.y(), s.gridBounds.min.z()}},
                          {"max", {s.gridBounds.max.x(), s.gridBounds.max.y(), s.gridBounds.max.z()}}};
      j["photons_per_second"] = s.seconds > 0 ? double(ps.photons) / s.seconds : 0.0;
      stats = std::make_unique<caustic::StagedOutput>(statsPath, "statistics");
      caustic::bake::writeJsonFile(j, *stats);
    }
    caustic::commitAll({&vdb, stats.get()});  // both or neither; an existing file is never removed
    if (!quiet) {
      std::fprintf(stderr,
                   "photons %llu (%llu with a specular first hit), segments %llu, active voxels %llu\n"
                   "specular power %.4g W of %.4g W emitted; %.3f s, peak memory %.1f MiB\nwrote %s\n",
                   (unsigned long long)ps.photons, (unsigned long long)ps.specularPhotons,
                   (unsigned long long)ps.segments, (unsigned long long)s.activeVoxels, s.specularPowerW,
                   s.emittedPowerW, s.seconds, double(s.peakRssBytes) / 1048576.0, outPath.c_str());
    }
    return 0;
  });
}
