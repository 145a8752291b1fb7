// Shard files and their merge; see shard_file.h.
#include "shard_file.h"

#include "vdb_io.h"

#include "scene/errors.h"
#include "scene/vdb_file_check.h"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <set>

namespace caustic::bake {
namespace {

constexpr const char* kShardPrefix = "caustic_shard_";  // this shard's own keys
constexpr const char* kMergePrefix = "caustic_merge_";  // keys every shard of a bake shares
constexpr int kShardFormat = 1;

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

openvdb::Vec3i toVec3i(const openvdb::Coord& c) { return openvdb::Vec3i(c.x(), c.y(), c.z()); }
openvdb::Coord toCoord(const openvdb::Vec3i& v) { return openvdb::Coord(v.x(), v.y(), v.z()); }

// A grid's tree and transform under a new name, without the metadata a file adds (file_bbox_*...).
template <class GridT>
typename GridT::Ptr bareCopy(const GridT& grid, const std::string& name) {
  auto copy = GridT::create(std::make_shared<typename GridT::TreeType>(grid.tree()));
  copy->setTransform(grid.transform().copy());
  copy->setName(name);
  copy->setGridClass(grid.getGridClass());
  return copy;
}

// One shard file, opened and described.
struct ShardFile {
  std::string path;
  openvdb::MetaMap::Ptr meta;
  int index = 0, count = 0;
  int64_t taskBegin = 0, taskEnd = 0, taskCount = 0;
};

template <class MetaT>
auto metaValue(const ShardFile& f, const std::string& key) {
  const auto m = f.meta->getMetadata<MetaT>(key);
  if (!m) throw InputError(FileLoc(f.path), "not a shard file of caustic-bake --shard: its metadata has no " + key);
  return m->value();
}

ShardFile describeShard(const std::string& path) {
  checkVdbFile(path, "shard file");  // a FIFO, a truncated file: refused before OpenVDB reads it
  ShardFile f;
  f.path = path;
  try {
    openvdb::io::File file(path);
    file.open(false);
    f.meta = file.getMetadata();
    file.close();
  } catch (const std::exception& e) {
    throw InputError(FileLoc(path), "cannot read the shard file: " + oneLine(e.what()));
  }
  const auto format = f.meta->getMetadata<openvdb::Int32Metadata>(std::string(kMergePrefix) + "format");
  if (!format)
    throw InputError(FileLoc(path), "not a shard file of caustic-bake --shard (no caustic_merge_format metadata; a caustics "
                                    "file from a whole bake needs no merge)");
  if (format->value() != kShardFormat)
    throw InputError(FileLoc(path), "shard file format " + std::to_string(format->value()) + ", this caustic-merge reads " +
                                        std::to_string(kShardFormat));
  f.index = metaValue<openvdb::Int32Metadata>(f, std::string(kShardPrefix) + "index");
  f.count = metaValue<openvdb::Int32Metadata>(f, std::string(kMergePrefix) + "shard_count");
  f.taskBegin = metaValue<openvdb::Int64Metadata>(f, std::string(kShardPrefix) + "task_begin");
  f.taskEnd = metaValue<openvdb::Int64Metadata>(f, std::string(kShardPrefix) + "task_end");
  f.taskCount = metaValue<openvdb::Int64Metadata>(f, std::string(kMergePrefix) + "task_count");
  if (f.count < 1 || f.index < 1 || f.index > f.count || f.taskBegin < 0 || f.taskBegin > f.taskEnd || f.taskEnd > f.taskCount)
    throw InputError(FileLoc(path), "the shard's number or tile range is inconsistent (shard " + std::to_string(f.index) + " of " +
                                        std::to_string(f.count) + ", tiles " + std::to_string(f.taskBegin) + ".." +
                                        std::to_string(f.taskEnd) + " of " + std::to_string(f.taskCount) + ")");
  return f;
}

// The first key (other than this shard's own) whose value differs between a and b, or "". The
// scene's path is not compared (farm nodes may reach the same scene by other paths): its content
// is, by caustic_scene_hash.
std::string firstDifference(const openvdb::MetaMap& a, const openvdb::MetaMap& b) {
  std::set<std::string> keys;
  for (auto it = a.beginMeta(); it != a.endMeta(); ++it) keys.insert(it->first);
  for (auto it = b.beginMeta(); it != b.endMeta(); ++it) keys.insert(it->first);
  for (const std::string& key : keys) {
    if (startsWith(key, kShardPrefix) || key == "caustic_scene") continue;
    const auto ma = a[key], mb = b[key];
    if (!ma || !mb || !(*ma == *mb)) return key;
  }
  return {};
}

std::string shownValue(const openvdb::MetaMap& m, const std::string& key) {
  const auto v = m[key];
  return v ? "'" + v->str() + "'" : "none";
}

}  // namespace

void writeShardVdb(const BakeResult& result, const Scene& scene, StagedOutput& out) {
  if (!result.shard) throw std::logic_error("writeShardVdb: the bake is not a shard");
  ShardSums& s = *result.shard;  // its sums move into the file's grids
  openvdb::MetaMap meta = causticsMetadata(result, scene);
  const std::string m = kMergePrefix, own = kShardPrefix;
  meta.insertMeta(m + "format", openvdb::Int32Metadata(kShardFormat));
  meta.insertMeta(m + "shard_count", openvdb::Int32Metadata(s.spec.count));
  meta.insertMeta(m + "task_count", openvdb::Int64Metadata(int64_t(s.taskCount)));
  meta.insertMeta(m + "fixed_point_exponent", openvdb::Int32Metadata(s.fine.scale().exponent));
  meta.insertMeta(m + "weak_media_factor", openvdb::Int32Metadata(s.finish.weakMediaFactor));
  meta.insertMeta(m + "fine_bounds_min", openvdb::Vec3IMetadata(toVec3i(s.finish.fineBounds.min())));
  meta.insertMeta(m + "fine_bounds_max", openvdb::Vec3IMetadata(toVec3i(s.finish.fineBounds.max())));
  meta.insertMeta(m + "model_error_grid", openvdb::BoolMetadata(s.finish.modelErrorGrid));
  meta.insertMeta(own + "index", openvdb::Int32Metadata(s.spec.index));
  meta.insertMeta(own + "task_begin", openvdb::Int64Metadata(int64_t(s.tasks.begin)));
  meta.insertMeta(own + "task_end", openvdb::Int64Metadata(int64_t(s.tasks.end)));
  meta.insertMeta(own + "voxels", openvdb::Int64Metadata(int64_t(result.stats.activeVoxels)));
  meta.insertMeta(own + "beams", openvdb::Int64Metadata(int64_t(result.stats.beams)));
  meta.insertMeta(own + "seconds", openvdb::DoubleMetadata(result.stats.seconds));

  openvdb::GridPtrVec grids;
  s.fine.moveIntoGrids(grids, "fine");
  s.weakMedia.moveIntoGrids(grids, "weak_media");
  for (auto& g : grids) g->setTransform(s.finish.transform->copy());
  if (s.keep) grids.push_back(bareCopy(*s.keep, "merge.keep"));
  if (s.skip) grids.push_back(bareCopy(*s.skip, "merge.skip"));
  if (result.extinction) grids.push_back(bareCopy(*result.extinction, "merge.extinction"));
  writeVdb(out, openvdb::GridCPtrVec(grids.begin(), grids.end()), meta);
}

MergeSummary mergeShards(const std::vector<std::string>& shardPaths, const std::string& outPath) {
  openvdb::initialize();
  if (shardPaths.empty()) throw InputError("caustic-merge: no shard files given");
  std::vector<PlannedOutput> outputs{{"-o", outPath}};
  checkOutputPaths(outputs, shardPaths);

  // 1. Every file is a shard of the same bake; every shard 1..N is there once.
  std::vector<ShardFile> files;
  for (const std::string& path : shardPaths) files.push_back(describeShard(path));
  const ShardFile& first = files.front();
  for (const ShardFile& f : files) {
    const std::string key = firstDifference(*first.meta, *f.meta);
    if (!key.empty())
      throw InputError(FileLoc(f.path), "a shard of another bake than " + first.path + ": " + key + " differs (" +
                                            shownValue(*f.meta, key) + " here, " + shownValue(*first.meta, key) +
                                            " there); every shard must come from the same scene, settings and program");
  }
  const int count = first.count;
  std::map<int, const ShardFile*> byIndex;
  for (const ShardFile& f : files) {
    const auto [it, inserted] = byIndex.emplace(f.index, &f);
    if (!inserted)
      throw InputError(FileLoc(f.path), "shard " + std::to_string(f.index) + " of " + std::to_string(count) +
                                            " is given twice (also " + it->second->path + "); nothing was written");
  }
  if (int(byIndex.size()) != count) {
    std::string missing;
    int shown = 0;
    for (int k = 1; k <= count; ++k)
      if (!byIndex.count(k) && shown++ < 10) missing += (missing.empty() ? "" : ", ") + std::to_string(k);
    if (count - int(byIndex.size()) > 10) missing += ", ...";
    throw InputError("caustic-merge: " + std::to_string(count - int(byIndex.size())) + " of the " + std::to_string(count) +
                     " shards " + (count - int(byIndex.size()) == 1 ? "is" : "are") + " missing (shard " + missing +
                     "; given: " + std::to_string(files.size()) + " files); nothing was written");
  }
  int64_t expectBegin = 0;
  for (const auto& [index, f] : byIndex) {
    if (f->taskBegin != expectBegin)
      throw InputError(FileLoc(f->path), "shard " + std::to_string(index) + "'s tiles start at " + std::to_string(f->taskBegin) +
                                             ", the shard before it ends at " + std::to_string(expectBegin));
    expectBegin = f->taskEnd;
  }
  if (expectBegin != first.taskCount)
    throw InputError(FileLoc(byIndex.rbegin()->second->path),
                     "the last shard ends at tile " + std::to_string(expectBegin) + " of " + std::to_string(first.taskCount));

  // 2. Their sums, added (exactly: in any order), and what finishing the grids reads.
  const FixedPointScale scale{metaValue<openvdb::Int32Metadata>(first, std::string(kMergePrefix) + "fixed_point_exponent")};
  ExactGridSum fine(scale), weakMedia(scale);
  openvdb::MaskGrid::Ptr keep, skip;
  openvdb::FloatGrid::Ptr extinction;
  openvdb::math::Transform::Ptr transform;
  for (const ShardFile& f : files) {
    try {
      openvdb::io::File file(f.path);
      file.open(false);
      const auto readGrid = [&](const std::string& name) -> openvdb::GridBase::Ptr {
        return file.hasGrid(name) ? file.readGrid(name) : nullptr;
      };
      ExactGridSum shardFine(scale), shardWeak(scale);
      shardFine.addGrids("fine", readGrid);
      shardWeak.addGrids("weak_media", readGrid);
      fine.add(shardFine);
      weakMedia.add(shardWeak);
      if (&f == &first) {
        transform = file.readGrid("fine.rgb.x.lo")->transform().copy();
        if (file.hasGrid("merge.keep")) keep = openvdb::gridPtrCast<openvdb::MaskGrid>(file.readGrid("merge.keep"));
        if (file.hasGrid("merge.skip")) skip = openvdb::gridPtrCast<openvdb::MaskGrid>(file.readGrid("merge.skip"));
        if (file.hasGrid("merge.extinction")) {
          auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("merge.extinction"));
          if (!g) throw std::runtime_error("the grid merge.extinction is not a float grid");
          extinction = bareCopy(*g, "");
        }
        if ((file.hasGrid("merge.keep") && !keep) || (file.hasGrid("merge.skip") && !skip))
          throw std::runtime_error("the grid merge.keep or merge.skip is not a mask grid");
      }
      file.close();
    } catch (const InputError&) {
      throw;
    } catch (const std::exception& e) {
      throw InputError(FileLoc(f.path), "cannot read the shard's grids: " + oneLine(e.what()));
    }
  }

  // 3. The grids, finished as the bake finishes them, and the caustics file.
  VolumeFinish finish;
  finish.weakMediaFactor = metaValue<openvdb::Int32Metadata>(first, std::string(kMergePrefix) + "weak_media_factor");
  finish.fineBounds = openvdb::CoordBBox(
      toCoord(metaValue<openvdb::Vec3IMetadata>(first, std::string(kMergePrefix) + "fine_bounds_min")),
      toCoord(metaValue<openvdb::Vec3IMetadata>(first, std::string(kMergePrefix) + "fine_bounds_max")));
  // What a hostile file could set to make the merge run away: the same ranges the bake allows.
  const openvdb::Coord lo = finish.fineBounds.min(), hi = finish.fineBounds.max();
  const auto inRange = [](const openvdb::Coord& c) {
    return std::abs(int64_t(c.x())) <= (int64_t(1) << 30) && std::abs(int64_t(c.y())) <= (int64_t(1) << 30) &&
           std::abs(int64_t(c.z())) <= (int64_t(1) << 30);
  };
  if (finish.weakMediaFactor < 0 || finish.weakMediaFactor > 64 || !inRange(lo) || !inRange(hi) || scale.exponent < -1074 ||
      scale.exponent > 1023)
    throw InputError(FileLoc(first.path), "the shard's caustic_merge_* metadata is out of range (weak_media_factor " +
                                              std::to_string(finish.weakMediaFactor) + ", fixed_point_exponent " +
                                              std::to_string(scale.exponent) + ", or the fine bounds)");
  finish.keep = keep.get();
  finish.skip = skip.get();
  finish.modelErrorGrid = metaValue<openvdb::BoolMetadata>(first, std::string(kMergePrefix) + "model_error_grid");
  finish.transform = transform;
  AccumulatedGrids grids = finishVolumeGrids(std::move(fine), std::move(weakMedia), finish);
  BakeResult result;
  result.fluence = grids.fluence;
  result.fluenceRgb = grids.fluenceRgb;
  result.flux = grids.flux;
  if (finish.modelErrorGrid) result.modelError = grids.modelError;
  result.extinction = extinction;

  // The metadata of shard 1 (its scene path, where the shards' differ), whatever the files' order.
  const ShardFile& one = *byIndex.begin()->second;
  openvdb::MetaMap meta;
  for (auto it = one.meta->beginMeta(); it != one.meta->endMeta(); ++it)
    if (!startsWith(it->first, kShardPrefix) && !startsWith(it->first, kMergePrefix)) meta.insertMeta(it->first, *it->second);
  StagedOutput out(outPath, "caustics grids");
  checkFiniteGrids(result, outPath);
  writeVdb(out, describedCausticGrids(result), meta);
  out.commit();

  MergeSummary summary;
  summary.shards = count;
  summary.activeVoxels = result.fluence->activeVoxelCount();
  for (const ShardFile& f : files) {
    if (const auto b = f.meta->getMetadata<openvdb::Int64Metadata>(std::string(kShardPrefix) + "beams"))
      summary.beams += uint64_t(b->value());
    if (const auto s = f.meta->getMetadata<openvdb::DoubleMetadata>(std::string(kShardPrefix) + "seconds"))
      summary.shardSeconds += s->value();
  }
  return summary;
}

}  // namespace caustic::bake
