// caustic-compare: error of a caustics grid against a reference (bench/grid_error.h), against
// the analytic flat-mirror reference (bench/mirror_reference.h), or of a rendered image against a
// reference render (--images, bench/image_error.h). Used by tools/bench. Parses
// options, calls the library, and is the only place that catches exceptions.
#include "grid_error.h"
#include "image_error.h"
#include "mirror_reference.h"

#include "bake/receiver_band.h"
#include "bake/vdb_io.h"

#include "scene/cli_main.h"
#include "scene/errors.h"
#include "scene/ray_tracer.h"
#include "scene/scene_json.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

namespace {

nlohmann::json toJson(const caustic::bench::GridError& e) {
  auto finite = [](double v) -> nlohmann::json { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"rel_l1", finite(e.relL1)},
          {"rel_rmse", finite(e.relRmse)},
          {"rel_max", finite(e.relMax)},
          {"rel_bias", finite(e.relBias())},
          {"voxels", e.voxels},
          {"test_only_voxels", e.testOnlyVoxels},
          {"reference_only_voxels", e.referenceOnlyVoxels},
          {"test_sum", e.testSum},
          {"reference_sum", e.referenceSum},
          {"max_abs_diff", e.maxAbsDiff},
          {"reference_max", e.referenceMax}};
}

nlohmann::json toJson(const caustic::bench::ImageError& e) {
  auto finite = [](double v) -> nlohmann::json { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"rel_l1", finite(e.relL1)},       {"rel_rmse", finite(e.relRmse)},   {"rel_max", finite(e.relMax)},
          {"rel_bias", finite(e.relBias())}, {"pixels", e.pixels},              {"test_sum", e.testSum},
          {"reference_sum", e.referenceSum}};
}

// Metrics go to stdout for tools/bench: a failed write there (a full disk, a closed pipe) is an
// error, not a success with missing numbers.
int finishOutput() {
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout)) throw caustic::OutputError("standard output: cannot write the metrics");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "caustic-compare: error of the fluence grid of TEST.vdb against REFERENCE.vdb over the union of\n"
      "their active voxels: fluence-weighted relative L1 = sum|a-b|/sum|b|, relative RMSE =\n"
      "sqrt(sum (a-b)^2 / sum b^2), relative max = max|a-b| / max|b|. With --analytic-mirror the\n"
      "reference is the box-averaged image-source fluence of a flat-mirror scene; with\n"
      "--write-reference it is also (or only, without TEST.vdb) written to a .vdb file. With --images,\n"
      "TEST and REFERENCE are rendered images (caustic-render's .exr) and the same metrics run over\n"
      "their pixels and RGB channels."};
  std::string testPath, referencePath, mirrorScenePath, writeReferencePath, regionScenePath;
  int samples = caustic::bench::kMirrorReferenceSamplesPerAxis;
  int threads = 0;
  double withinVoxels = 1.0;
  bool json = false, images = false;
  app.add_option("test", testPath, "grids to evaluate (.vdb from caustic-bake or caustic-photons)");
  app.add_option("reference", referencePath, "reference grids (.vdb)");
  app.add_option("--analytic-mirror", mirrorScenePath,
                 "use the analytic image-source reference of this flat-mirror scene (JSON)");
  app.add_option("--samples", samples, "analytic reference: K^3 quasi-random points per voxel (default K = 8)")
      ->check(CLI::Range(1, 64));
  app.add_option("--write-reference", writeReferencePath, "write the analytic reference grid to this .vdb");
  app.add_option("--region-scene", regionScenePath,
                 "also compare over the voxels within --within voxels of this scene's diffuse receivers\n"
                 "(what a surface lookup reads)");
  app.add_option("--within", withinVoxels, "distance of the --region-scene region, in voxels (default 1)")
      ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "worker threads for the analytic reference (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--images", images, "TEST and REFERENCE are rendered images of the same size (e.g. .exr), not grids");
  app.add_flag("--json", json, "print the metrics as JSON on stdout");
  if (const int status = caustic::parseCommandLine(app, argc, argv, "caustic-compare"); status >= 0) return status;

  return caustic::runReportingErrors("caustic-compare", [&]() -> int {
    openvdb::initialize();
    namespace bench = caustic::bench;
    if (images) {
      if (!mirrorScenePath.empty() || !writeReferencePath.empty() || !regionScenePath.empty())
        throw caustic::InputError("--images compares two images: --analytic-mirror, --write-reference and "
                                  "--region-scene are for grids");
      if (testPath.empty() || referencePath.empty()) throw caustic::InputError("--images needs TEST and REFERENCE images");
      const bench::ImageError e = bench::compareImages(testPath, referencePath);
      if (json) {
        nlohmann::json j = toJson(e);
        j["test"] = testPath;
        j["reference"] = referencePath;
        std::cout << j.dump(2) << "\n";
      } else {
        std::printf("image: rel L1 %.5g  rel RMSE %.5g  rel max %.5g  bias %+.4g  over %llu pixels\n", e.relL1,
                    e.relRmse, e.relMax, e.relBias(), (unsigned long long)e.pixels);
      }
      return finishOutput();
    }
    if (!writeReferencePath.empty())
      caustic::checkOutputPaths({{"--write-reference", writeReferencePath}}, {testPath, mirrorScenePath, regionScenePath});
    openvdb::FloatGrid::Ptr reference;
    if (!mirrorScenePath.empty()) {
      if (!referencePath.empty()) throw caustic::InputError("give either REFERENCE.vdb or --analytic-mirror, not both");
      const caustic::Scene scene = caustic::loadScene(mirrorScenePath);
      const caustic::RayTracer tracer(scene);
      reference = bench::flatMirrorFluence(scene, tracer, samples, threads);
      if (!writeReferencePath.empty())
        caustic::bake::writeVdbFile(writeReferencePath, "reference grid", openvdb::GridCPtrVec{reference});
      if (testPath.empty()) {
        if (writeReferencePath.empty()) throw caustic::InputError("nothing to do: give TEST.vdb or --write-reference");
        if (json) std::cout << nlohmann::json{{"reference", writeReferencePath}, {"active_voxels", reference->activeVoxelCount()}}.dump() << "\n";
        return finishOutput();
      }
    } else {
      if (testPath.empty() || referencePath.empty())
        throw caustic::InputError("give TEST.vdb and REFERENCE.vdb (or --analytic-mirror SCENE.json)");
      if (!writeReferencePath.empty()) throw caustic::InputError("--write-reference needs --analytic-mirror");
      reference = bench::readFluenceGrid(referencePath);
    }
    const auto test = bench::readFluenceGrid(testPath);

    // Over the union of active voxels, and (with --region-scene) over the voxels near receivers.
    const bench::GridError e = bench::compareFluence(*test, *reference);
    std::optional<bench::GridError> near;
    if (!regionScenePath.empty()) {
      const caustic::Scene scene = caustic::loadScene(regionScenePath);
      openvdb::CoordBBox box = test->evalActiveVoxelBoundingBox();
      box.expand(reference->evalActiveVoxelBoundingBox());
      openvdb::MaskGrid::Ptr region = box.empty()
          ? openvdb::MaskGrid::create()
          : caustic::bake::receiverBandMask(scene, test->voxelSize()[0], withinVoxels, box);
      near = bench::compareFluence(*test, *reference, region.get());
    }
    if (json) {
      nlohmann::json j = toJson(e);
      j["test"] = testPath;
      j["reference"] = mirrorScenePath.empty() ? referencePath : "analytic-mirror:" + mirrorScenePath;
      if (near) {
        j["region"] = toJson(*near);
        j["region"]["within_voxels"] = withinVoxels;
      }
      std::cout << j.dump(2) << "\n";
    } else {
      auto line = [](const char* what, const bench::GridError& g) {
        std::printf("%s: rel L1 %.5g  rel RMSE %.5g  rel max %.5g  bias %+.4g  over %llu voxels (%llu test only, %llu reference only)\n",
                    what, g.relL1, g.relRmse, g.relMax, g.relBias(), (unsigned long long)g.voxels,
                    (unsigned long long)g.testOnlyVoxels, (unsigned long long)g.referenceOnlyVoxels);
      };
      line("all active voxels", e);
      if (near) line("near receivers", *near);
    }
    return finishOutput();
  });
}
