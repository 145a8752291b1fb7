// caustic-bake: bakes the specular light flux of a scene's lights into a sparse OpenVDB
// file. Parses options, calls the library, and is the only place that catches exceptions.
#include "bake_report.h"
#include "baker.h"
#include "nanovdb_io.h"
#include "process_memory.h"
#include "spectral_response.h"
#include "vdb_io.h"

#include "scene/atomic_write.h"
#include "scene/cli_main.h"
#include "scene/errors.h"
#include "scene/image_check.h"
#include "scene/scene_file.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <vector>

namespace {

// True if `path` ends with `ext` (".png"), in any case.
bool endsWith(const std::string& path, const std::string& ext) {
  if (path.size() < ext.size()) return false;
  std::string tail = path.substr(path.size() - ext.size());
  std::transform(tail.begin(), tail.end(), tail.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return tail == ext;
}
bool endsWithPng(const std::string& path) { return endsWith(path, ".png"); }

// OUT_STEM.lightmap.NAME.exr beside OUT, NAME's characters outside [A-Za-z0-9_-] replaced by '_'
// (glTF shape names hold a '/').
std::string defaultLightmapPath(const std::string& outPath, const std::string& receiver) {
  std::string name = receiver;
  for (char& c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) c = '_';
  const std::filesystem::path out(outPath);
  return (out.parent_path() / (out.stem().string() + ".lightmap." + name + ".exr")).string();
}

// The picture of light `l` when a scene has several lights (as the baker names it: "_light<l>"
// before the extension).
std::string lightPicturePath(const std::string& path, size_t l) {
  const auto dot = path.rfind('.');
  return path.substr(0, dot) + "_light" + std::to_string(l) + (dot == std::string::npos ? "" : path.substr(dot));
}

std::string replaceAll(std::string s, const std::string& from, const std::string& to) {
  if (from.empty()) return s;
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) s.replace(at, from.size(), to);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "caustic-bake: trace light beams from the lights (point, spot, sun) of SCENE (.json, or glTF 2.0 .gltf/.glb) through perfect\n"
      "reflections and refractions and write the caustic flux (fluence, RGB fluence and flux\n"
      "vector, W/m^2) into a sparse OpenVDB file. See docs/scene-format.md and docs/grid-format.md."};
  std::string scenePath, outPath, statsPath;
  caustic::bake::BakeOptions options;
  app.add_option("scene", scenePath, "scene description (native JSON, or glTF 2.0 .gltf/.glb)")->required();
  app.add_option("-o,--output", outPath, "output .vdb file")->required();
  std::string nanovdbPath;
  app.add_option("--nanovdb", nanovdbPath, "also write the grids as a NanoVDB file (.nvdb; names and classes, no metadata)");
  caustic::BakeOverrides overrides;
  app.add_option("--settings", overrides.settingsPath,
                 "bake settings file: a JSON object with the keys of a scene's \"bake\" object (docs/scene-format.md); "
                 "replaces the scene's (a glTF scene's default from its size)");
  app.add_option("--voxel-size", overrides.voxelSize,
                 "voxel size in scene units (overrides the scene's, the settings file's or the glTF default: "
                 "the largest extent of the geometry / 256)")
      ->check(CLI::PositiveNumber);
  app.add_option("--stats", statsPath, "also write the bake statistics as JSON to this file");
  app.add_option("--light-image", options.lightImagePicture,
                 "also write the subdivided light image as a PNG (cube faces +x -x +y / -y +z -z; "
                 "brighter: finer cells; dark edges: cell borders)");
  double tolerance = -1.0;
  app.add_option("--tolerance", tolerance,
                 "refine the light image until the triangle-area and wavefront flux densities agree to this "
                 "fraction at every beam's receiver, or the maximum level is reached (overrides bake.tolerance; "
                 "the summary says which)")
      ->check(CLI::NonNegativeNumber);
  std::string fluxModel;
  app.add_option("--flux-model", fluxModel, "flux density of smooth beams (overrides bake.flux_model)")
      ->check(CLI::IsMember({"triangle-area", "wavefront", "auto"}));
  app.add_flag("--error-grid", options.modelErrorGrid,
               "also write the grid flux_model_error: |wavefront - triangle-area| flux density per voxel, "
               "the a-posteriori error estimate (W/m^2)");
  bool storeDirect = false;
  app.add_flag("--store-direct-light-in-media", storeDirect,
               "also store the light that has only crossed index-matched boundaries (\"interface\" shapes): the "
               "direct light inside bounded fog, for a DCC tool with no lamps (overrides "
               "bake.store_direct_light_in_media; the file's caustic_direct_light_stored says so, and caustic-render "
               "then adds none of it)");
  int wavelengths = 0;
  app.add_option("--wavelengths", wavelengths,
                 "wavelength samples where a beam splits at a dispersive dielectric (overrides "
                 "bake.wavelengths.samples, default 8; scenes without dispersion ignore it)")
      ->check(CLI::Range(2, 64));
  bool noSpread = false;
  app.add_flag("--no-wavelength-spread", noSpread,
               "deposit each wavelength sample alone instead of spreading the flux between neighbouring samples "
               "(shows the bands the spread removes; for comparison)");
  std::vector<std::string> lightmapArgs;
  app.add_option("--lightmap", lightmapArgs,
                 "also write the caustic irradiance on receiver NAME (a diffuse shape with texture coordinates: a quad, a "
                 "disk, a glTF/OBJ mesh with UVs) as a float RGB EXR in its UV space (W/m^2, glTF's UV convention), from "
                 "the beams' footprints on it; NAME=FILE.exr names the file, else OUT_STEM.lightmap.NAME.exr beside -o. "
                 "Repeat for several receivers")
      ->allow_extra_args(false)  // one NAME[=FILE] per --lightmap (SCENE may follow it)
      ->take_all();              // every occurrence kept
  int lightmapResolution = 512;
  app.add_option("--lightmap-resolution", lightmapResolution, "texels per lightmap edge (default 512)")
      ->check(CLI::Range(1, caustic::bake::kMaxLightmapResolution));
  app.add_flag("-q,--quiet", options.quiet, "no progress line and no summary");
  // A plain range: CLI::NonNegativeNumber's message prints its upper end, the largest double, in
  // 309 digits.
  app.add_option("--threads", options.threads, "worker threads (0: all cores; at most 4096)")->check(CLI::Range(0, 4096));
  app.footer("Exit status: 0 on success, 1 for bad input (options, scene, meshes, output paths), 2 when the bake "
             "cannot finish (a memory estimate or the working set over bake.memory_limit_gib, an output that cannot "
             "be written: existing files are left untouched), 128 + N when killed by signal N.");
  if (const int status = caustic::parseCommandLine(app, argc, argv, "caustic-bake"); status >= 0) return status;

  return caustic::runReportingErrors("caustic-bake", [&]() -> int {
    // Every output path is checked before any work: a bake never fails late on one of them.
    std::vector<caustic::PlannedOutput> outputs{{"-o", outPath}};
    if (!statsPath.empty()) outputs.push_back({"--stats", statsPath});
    if (!nanovdbPath.empty()) outputs.push_back({"--nanovdb", nanovdbPath});
    for (const std::string& arg : lightmapArgs) {
      caustic::bake::LightmapRequest r;
      const auto eq = arg.find('=');
      r.receiver = arg.substr(0, eq);
      r.path = eq == std::string::npos ? defaultLightmapPath(outPath, r.receiver) : arg.substr(eq + 1);
      if (r.receiver.empty()) throw caustic::InputError("--lightmap '" + arg + "': expected NAME or NAME=FILE.exr");
      if (!endsWith(r.path, ".exr"))
        throw caustic::InputError("--lightmap " + r.receiver + ": the lightmap must be an .exr file, got '" + r.path + "'");
      r.width = r.height = lightmapResolution;
      options.lightmaps.push_back(r);
      outputs.push_back({"--lightmap " + r.receiver, r.path});
    }
    const std::string picturePath = options.lightImagePicture;
    if (!picturePath.empty()) {
      if (!endsWithPng(picturePath))
        throw caustic::InputError("--light-image: the picture must be a .png file, got '" + picturePath + "'");
      outputs.push_back({"--light-image", picturePath});
    }
    std::vector<std::string> inputs{scenePath, overrides.settingsPath};
    caustic::checkOutputPaths(outputs, inputs);
    caustic::Scene scene = caustic::loadSceneFile(scenePath, "caustic-bake");
    caustic::applyBakeOverrides(scene, overrides);
    // Every file the scene read (meshes, glTF buffers and images, density grids) is an input too:
    // checked before any work, as the scene and settings files were above.
    inputs = scene.inputFiles;
    caustic::checkOutputPaths(outputs, inputs);
    if (tolerance >= 0.0) scene.bake.tolerance = tolerance;
    if (wavelengths > 0) scene.bake.wavelengthSamples = wavelengths;
    if (noSpread) scene.bake.spreadWavelengths = false;
    if (storeDirect) scene.bake.storeDirectLightInMedia = true;
    if (!fluxModel.empty())
      scene.bake.fluxModel = fluxModel == "wavefront" ? caustic::FluxModel::Wavefront
                             : fluxModel == "auto"    ? caustic::FluxModel::Auto
                                                      : caustic::FluxModel::TriangleArea;

    // Every output goes to a temporary file beside it; all are renamed into place together at the
    // end, so a failure (a full disk, a signal) leaves every existing file as it was.
    caustic::StagedOutput vdb(outPath, "caustics grids");
    std::unique_ptr<caustic::StagedOutput> stats;
    if (!statsPath.empty()) stats = std::make_unique<caustic::StagedOutput>(statsPath, "statistics");
    std::unique_ptr<caustic::StagedOutput> nanovdb;
    if (!nanovdbPath.empty()) nanovdb = std::make_unique<caustic::StagedOutput>(nanovdbPath, "NanoVDB grids");
    std::vector<std::unique_ptr<caustic::StagedOutput>> lightmaps;
    for (const auto& r : options.lightmaps)
      lightmaps.push_back(std::make_unique<caustic::StagedOutput>(r.path, "lightmap of " + r.receiver));
    std::vector<std::unique_ptr<caustic::StagedOutput>> pictures;
    if (!picturePath.empty()) {
      // The baker writes one picture per light, "NAME_light<i>.png" when there are several: it is
      // given a temporary name, and the pictures are checked and renamed with the other outputs.
      const size_t lights = scene.lights.size();
      if (lights == 1) {
        pictures.push_back(std::make_unique<caustic::StagedOutput>(picturePath, "light-image picture"));
        options.lightImagePicture = pictures.back()->temporaryPath();
      } else {
        const std::string stagedBase = caustic::temporaryPathFor(picturePath);
        for (size_t l = 0; l < lights; ++l) {
          const std::string finalPath = lightPicturePath(picturePath, l);
          outputs.push_back({"--light-image (light " + std::to_string(l) + ")", finalPath});
          pictures.push_back(std::make_unique<caustic::StagedOutput>(finalPath, "light-image picture",
                                                                     lightPicturePath(stagedBase, l)));
        }
        caustic::checkOutputPaths(outputs, inputs);
        options.lightImagePicture = stagedBase;
      }
    }

    caustic::bake::checkDispersionAtSamples(scene);  // the settings are final: the very wavelengths sampled

    const caustic::RayTracer tracer(scene);
    caustic::bake::BakeResult result;
    try {
      result = caustic::bake::bakeCaustics(scene, tracer, options);
    } catch (const caustic::OutputError& e) {  // a picture: name the user's path, not the temporary one
      std::string message = e.what();
      for (const auto& picture : pictures) message = replaceAll(message, picture->temporaryPath(), picture->path());
      throw caustic::OutputError(message);
    } catch (const caustic::bake::WorkingSetError& e) {
      throw caustic::ResourceError(scenePath + ": " + e.what());
    }
    caustic::bake::checkFinitePower(scene, result.stats);  // a NaN power is an error, never a skip
    for (auto& picture : pictures) {
      picture->adoptWritten();
      try {
        caustic::verifyImageFile(picture->temporaryPath());
      } catch (const caustic::OutputError& e) {
        picture->fail(e.what());
      }
    }
    caustic::bake::writeCausticsVdb(result, scene, vdb);  // checks the grids are finite first
    if (nanovdb) caustic::bake::writeNanoVdb(*nanovdb, caustic::bake::describedCausticGrids(result));
    if (stats) caustic::bake::writeJsonFile(caustic::bake::statsToJson(result.stats), *stats);
    for (size_t m = 0; m < lightmaps.size(); ++m) {
      caustic::bake::writeLightmapExr(result.lightmaps[m], *lightmaps[m]);
      try {
        caustic::verifyImageFile(lightmaps[m]->temporaryPath());
      } catch (const caustic::OutputError& e) {
        lightmaps[m]->fail(e.what());
      }
    }
    std::vector<caustic::StagedOutput*> staged{&vdb, stats.get(), nanovdb.get()};
    for (auto& lightmap : lightmaps) staged.push_back(lightmap.get());
    for (auto& picture : pictures) staged.push_back(picture.get());
    caustic::commitAll(staged);
    // An empty bake is not an error (a scene can be lit only directly), but it is never silent.
    if (const std::string why = caustic::bake::emptyGridReason(scene, result.stats); !why.empty())
      std::cerr << "caustic-bake: warning: " << scenePath << ": the grids are empty: " << why << "\n";
    for (const auto& m : result.lightmaps)
      if (const std::string why = caustic::bake::lightmapWarning(m); !why.empty())
        std::cerr << "caustic-bake: warning: " << m.path << ": " << why << "\n";
    if (!options.quiet) {
      std::error_code ec;
      const auto bytes = std::filesystem::file_size(outPath, ec);
      std::cerr << caustic::bake::formatSummary(result.stats, ec ? 0 : bytes);
      for (const auto& m : result.lightmaps)
        std::cerr << "lightmap of " << m.receiver << ": " << m.powerW << " W on " << m.surfaceArea << " m^2\n";
      std::cerr << "wrote " << outPath << "\n";
      for (const auto& m : result.lightmaps) std::cerr << "wrote " << m.path << "\n";
    }
    return caustic::kExitOk;
  });
}
