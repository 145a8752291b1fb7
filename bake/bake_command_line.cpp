#include "bake_command_line.h"

#include "lightmap.h"

#include "scene/errors.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>

namespace caustic::bake {
namespace {

// True if `path` ends with `ext` (".png"), in any case.
bool endsWith(const std::string& path, const std::string& ext) {
  if (path.size() < ext.size()) return false;
  std::string tail = path.substr(path.size() - ext.size());
  std::transform(tail.begin(), tail.end(), tail.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return tail == ext;
}

// OUT_STEM.lightmap.NAME.exr beside OUT, NAME's characters outside [A-Za-z0-9_-] replaced by '_'
// (glTF shape names hold a '/'). Where OUT has a frame token, the token goes last, where image
// sequence imports look for the frame number: OUT.####.vdb -> OUT.lightmap.NAME.####.exr.
std::string defaultLightmapPath(const std::string& outPath, const std::string& receiver) {
  std::string name = receiver;
  for (char& c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) c = '_';
  const std::filesystem::path out(outPath);
  const SplitStem split = splitFrameToken(out.stem().string());
  const std::string stem = split.stem.empty() ? "" : split.stem + ".";
  return (out.parent_path() / (stem + "lightmap." + name + (split.token.empty() ? "" : "." + split.token) + ".exr")).string();
}

}  // namespace

std::string lightPicturePath(const std::string& path, size_t l) {
  const auto dot = path.rfind('.');
  return path.substr(0, dot) + "_light" + std::to_string(l) + (dot == std::string::npos ? "" : path.substr(dot));
}

void BakeCommandLine::addOptions(CLI::App& app) {
  app.add_option("scene", scenePath, "scene description (native JSON, or glTF 2.0 .gltf/.glb)")->required();
  app.add_option("-o,--output", outPath, "output .vdb file (required unless --write-shard-plan)");
  app.add_option("--nanovdb", nanovdbPath, "also write the grids as a NanoVDB file (.nvdb; names and classes, no metadata)");
  app.add_option("--nanovdb-codec", nanovdbCodec,
                 "values of the NanoVDB file's float grids: float (the .vdb's exactly, default), fp16 (16 bits between "
                 "each leaf's extremes), fpN (the fewest bits per leaf that keep every voxel within 0.1% of the grid's "
                 "peak); fluence_rgb and flux stay float (NanoVDB has no quantized vectors)")
      ->check(CLI::IsMember({"float", "fp16", "fpN"}));
  app.add_option("--nanovdb-compression", nanovdbCompression,
                 "compression of the NanoVDB file: none (default; any NanoVDB reader), zip or blosc (readers built "
                 "with that codec)")
      ->check(CLI::IsMember({"none", "zip", "blosc"}));
  app.add_option("--settings", overrides.settingsPath,
                 "bake settings file: a JSON object with any of the keys of a scene's \"bake\" object "
                 "(docs/scene-format.md); each key given replaces the scene's setting (a glTF scene's default), "
                 "the others stay; the options below override it in turn");
  app.add_option("--voxel-size", overrides.voxelSize,
                 "voxel size in scene units (overrides the scene's, the settings file's or the glTF default: "
                 "the largest extent of the geometry / 256)")
      ->check(CLI::PositiveNumber);
  app.add_option("--stats", statsPath, "also write the bake statistics as JSON to this file");
  app.add_option("--light-image", picturePath,
                 "also write the subdivided light image as a PNG (cube faces +x -x +y / -y +z -z; "
                 "brighter: finer cells; dark edges: cell borders)");
  app.add_option("--tolerance", tolerance,
                 "refine the light image until the triangle-area and wavefront flux densities agree to this "
                 "fraction at every beam's receiver, or the maximum level is reached (overrides bake.tolerance; "
                 "the summary says which)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--quality", quality,
                 "light-image refinement from the voxel size: each light's maximum level is the least at which a "
                 "finest light-image cell, at its farthest specular shape, spans at most 2 (draft), 1 (default) or "
                 "1/4 (final) voxels (overrides bake.quality and bake.light_image_max_level; a glTF scene's "
                 "default is 'default'; docs/scene-format.md)")
      ->check(CLI::IsMember({"draft", "default", "final"}));
  app.add_option("--flux-model", fluxModel, "flux density of smooth beams (overrides bake.flux_model)")
      ->check(CLI::IsMember({"triangle-area", "wavefront", "auto"}));
  app.add_flag("--error-grid", options.modelErrorGrid,
               "also write the grid flux_model_error: |wavefront - triangle-area| flux density per voxel, "
               "the a-posteriori error estimate (W/m^2)");
  app.add_flag("--store-direct-light-in-media", storeDirectLight,
               "also store the light that has only crossed index-matched boundaries (\"interface\" shapes): the "
               "direct light inside bounded fog, for a DCC tool with no lamps (overrides "
               "bake.store_direct_light_in_media; the file's caustic_direct_light_stored says so, and caustic-render "
               "then adds none of it)");
  app.add_option("--wavelengths", wavelengths,
                 "wavelength samples where a beam splits at a dispersive dielectric (overrides "
                 "bake.wavelengths.samples, default 8; scenes without dispersion ignore it)")
      ->check(CLI::Range(2, 64));
  app.add_flag("--no-wavelength-spread", noWavelengthSpread,
               "deposit each wavelength sample alone instead of spreading the flux between neighbouring samples "
               "(shows the bands the spread removes; for comparison)");
  app.add_option("--lightmap", lightmapArgs,
                 "also write the caustic irradiance on receiver NAME (a diffuse shape with texture coordinates: a quad, a "
                 "disk, a glTF/OBJ mesh with UVs; glTF: MESH/PRIMITIVE, or the object (node) name, OBJECT or OBJECT/PRIMITIVE) "
                 "as a float RGB EXR in its UV space (W/m^2, glTF's UV convention), from "
                 "the beams' footprints on it; NAME=FILE.exr names the file, else OUT_STEM.lightmap.NAME.exr beside -o. "
                 "Repeat for several receivers")
      ->allow_extra_args(false)  // one NAME[=FILE] per --lightmap (SCENE may follow it)
      ->take_all();              // every occurrence kept
  app.add_option("--lightmap-resolution", lightmapResolution, "texels per lightmap edge (default 512)")
      ->check(CLI::Range(1, kMaxLightmapResolution));
  CLI::Option* framesOption =
      app.add_option("--frames", framesArg,
                     "bake frames A to B (every STEP-th): one bake per frame, each the same as baking that frame alone "
                     "(--frames 12-12). A glTF SCENE's animations (node translation, rotation, scale; LINEAR or STEP) are "
                     "sampled at time frame / fps; a native SCENE is a numbered sequence of files, scene.####.json. Every "
                     "output path needs the token #### (the frame number, zero-padded to four digits): -o OUT.####.vdb. "
                     "Each frame's outputs are written together like a single bake's; a failure at a frame leaves that "
                     "frame's files as they were, and the frames written before it stay written")
          ->type_name("A-B[:STEP]");
  app.add_option("--fps", framesPerSecond, "frames per second of --frames (default 24): frame f is at time f / fps seconds")
      ->check(CLI::PositiveNumber)
      ->needs(framesOption);
  app.add_flag("--no-incremental", noIncremental,
               "with --frames, bake every frame in full. By default a frame traces again only the light-image tiles "
               "whose rays met a shape that changed since the previous frame and reuses the others' deposits: the "
               "grids are the same bit for bit, and a frame costs what its traced tiles cost (the summary says how many "
               "were traced, or why the frame was baked in full)")
      ->needs(framesOption);
  app.add_option("--shard", shardArg,
                 "bake only shard K of N, for a render farm: the K-th of N runs of the light-image tiles (balanced by "
                 "their refinement), written to -o as a partial file of exact sums; caustic-merge adds the N shard files "
                 "into the caustics file a whole bake writes, byte for byte. Every shard needs the same scene, settings "
                 "and program. With --frames, every frame's shard K. Not with --lightmap, --nanovdb, --light-image")
      ->type_name("K/N");
  app.add_option("--write-shard-plan", writeShardPlanPath,
                 "for a render farm: run only pass 1 of the light images (their refinement, which every shard needs) "
                 "and write it to this file, the shard plan, instead of baking (no -o); each --shard then reads it with "
                 "--shard-plan instead of tracing pass 1 again. With --frames, one plan per frame (its path needs ####)")
      ->type_name("PLAN");
  app.add_option("--shard-plan", shardPlanPath,
                 "with --shard: take pass 1 from this shard plan (written by --write-shard-plan for the same scene, "
                 "settings and program; refused otherwise) instead of tracing it: the same shard file, bit for bit, "
                 "for less work")
      ->type_name("PLAN");
  app.add_flag("-q,--quiet", options.quiet, "no progress line and no summary");
  app.add_option_function<std::string>(
         "--progress-format",
         [this](const std::string& format) {
           options.progressFormat = format == "json" ? ProgressFormat::Json : ProgressFormat::Line;
         },
         "line (default): a progress line on stderr, updated in place; json: for programs, one JSON object per "
         "line on stderr at the start and end of each stage (light image, rasterizing, writing) and at most four "
         "times a second between, {\"progress\": {\"label\", \"done\", \"total\", \"seconds\"[, \"finished\": true]}}, "
         "with --quiet too; warnings and the summary stay text")
      ->check(CLI::IsMember({"line", "json"}))
      ->type_name("line|json");
  // A plain range: CLI::NonNegativeNumber's message prints its upper end, the largest double, in
  // 309 digits.
  app.add_option("--threads", options.threads, "worker threads (0: all cores; at most 4096)")->check(CLI::Range(0, 4096));
  app.footer("Exit status: 0 on success, 1 for bad input (options, scene, meshes, output paths), 2 when the bake "
             "cannot finish (a memory estimate or the working set over bake.memory_limit_gib, an output that cannot "
             "be written: existing files are left untouched), 128 + N when killed by signal N.");
}

std::vector<PlannedOutput> BakeCommandLine::plannedOutputs() const {
  if (!writeShardPlanPath.empty()) return {{"--write-shard-plan", writeShardPlanPath}};
  std::vector<PlannedOutput> outputs{{"-o", outPath}};
  if (!statsPath.empty()) outputs.push_back({"--stats", statsPath});
  if (!nanovdbPath.empty()) outputs.push_back({"--nanovdb", nanovdbPath});
  for (const LightmapRequest& r : options.lightmaps) outputs.push_back({"--lightmap " + r.receiver, r.path});
  if (!picturePath.empty()) outputs.push_back({"--light-image", picturePath});
  return outputs;
}

BakeCommandLine BakeCommandLine::atFrame(int frame) const {
  BakeCommandLine c = *this;
  for (std::string* path : {&c.scenePath, &c.outPath, &c.statsPath, &c.nanovdbPath, &c.picturePath, &c.shardPlanPath,
                            &c.writeShardPlanPath})
    *path = framePath(*path, frame);
  for (LightmapRequest& r : c.options.lightmaps) r.path = framePath(r.path, frame);
  return c;
}

std::vector<PlannedOutput> BakeCommandLine::validate() {
  options.lightmaps.clear();
  for (const std::string& arg : lightmapArgs) {
    LightmapRequest r;
    const auto eq = arg.find('=');
    r.receiver = arg.substr(0, eq);
    r.path = eq == std::string::npos ? defaultLightmapPath(outPath, r.receiver) : arg.substr(eq + 1);
    if (r.receiver.empty()) throw InputError("--lightmap '" + arg + "': expected NAME or NAME=FILE.exr");
    if (!endsWith(r.path, ".exr"))
      throw InputError("--lightmap " + r.receiver + ": the lightmap must be an .exr file, got '" + r.path + "'");
    r.width = r.height = lightmapResolution;
    options.lightmaps.push_back(r);
  }
  if (!picturePath.empty() && !endsWith(picturePath, ".png"))
    throw InputError("--light-image: the picture must be a .png file, got '" + picturePath + "'");
  options.keepLightImagePictures = !picturePath.empty();
  nanovdb.values = nanoVdbValuesNamed(nanovdbCodec);
  nanovdb.compression = nanoVdbCompressionNamed(nanovdbCompression);
  options.shard.reset();
  if (!shardArg.empty()) {
    options.shard = parseShardSpec(shardArg, "--shard");
    const auto refuse = [&](bool given, const char* option, const char* why) {
      if (given)
        throw InputError(std::string("--shard with ") + option + ": " + why +
                         "; bake it without --shard, or merge the shards (caustic-merge) and take it from the whole bake");
    };
    refuse(!options.lightmaps.empty(), "--lightmap", "a shard holds the sums of the volume grids only");
    refuse(!nanovdbPath.empty(), "--nanovdb", "a shard file is not a caustics file");
    refuse(!picturePath.empty(), "--light-image", "the light image is the same in every shard");
  }
  if (!writeShardPlanPath.empty()) {
    const auto refuse = [&](bool given, const char* option) {
      if (given)
        throw InputError(std::string("--write-shard-plan with ") + option +
                         ": a plan run writes the shard plan alone; bake the shards with --shard K/N --shard-plan " +
                         writeShardPlanPath);
    };
    refuse(!outPath.empty(), "-o");
    refuse(!statsPath.empty(), "--stats");
    refuse(!nanovdbPath.empty(), "--nanovdb");
    refuse(!options.lightmaps.empty(), "--lightmap");
    refuse(!picturePath.empty(), "--light-image");
    refuse(options.shard.has_value(), "--shard");
    refuse(!shardPlanPath.empty(), "--shard-plan");
    refuse(options.modelErrorGrid, "--error-grid");
  } else if (outPath.empty()) {
    throw InputError("--output is required (-o OUT.vdb) unless --write-shard-plan is given");
  }
  if (!shardPlanPath.empty() && !options.shard)
    throw InputError("--shard-plan without --shard: a plan is read by the shards of a farm bake (--shard K/N)");
  std::vector<PlannedOutput> outputs = plannedOutputs();
  frames.reset();
  if (framesArg.empty()) return outputs;
  frames = parseFrameRange(framesArg);
  if (!(framesPerSecond > 0.0) || !std::isfinite(framesPerSecond))
    throw InputError("--fps: expected a number of frames per second > 0");
  for (const PlannedOutput& o : outputs) checkFramePattern(o.option, o.path);
  if (hasFrameToken(scenePath)) {
    checkFramePattern("SCENE", scenePath);
  } else if (!isGltfPath(scenePath)) {
    throw InputError("--frames: SCENE '" + scenePath + "' is a native scene, which has no animation; name a numbered "
                     "sequence of scene files instead, with #### for the frame number (scene.####.json: frame 12 is "
                     "scene.0012.json), or a glTF file with animations");
  }
  return outputs;
}

void BakeCommandLine::applyTo(Scene& scene) const {
  if (tolerance >= 0.0) scene.bake.tolerance = tolerance;
  if (wavelengths > 0) scene.bake.wavelengthSamples = wavelengths;
  if (noWavelengthSpread) scene.bake.spreadWavelengths = false;
  if (!quality.empty())
    scene.bake.quality = quality == "draft"   ? LightImageQuality::Draft
                         : quality == "final" ? LightImageQuality::Final
                                              : LightImageQuality::Default;
  if (storeDirectLight) scene.bake.storeDirectLightInMedia = true;
  if (!fluxModel.empty())
    scene.bake.fluxModel = fluxModel == "wavefront" ? FluxModel::Wavefront
                           : fluxModel == "auto"    ? FluxModel::Auto
                                                    : FluxModel::TriangleArea;
}

}  // namespace caustic::bake
