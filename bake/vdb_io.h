// Writing .vdb files safely (issue 12): the grids go through a checked stream (every write,
// flush, fsync and close checked; scene/atomic_write.h) into a temporary file that is renamed
// into place, and grids holding a non-finite value are refused before anything is written.
// writeCausticsVdb(result, scene, path) and readCausticsVdb are declared in baker.h.
#pragma once
#include "baker.h"

#include "scene/atomic_write.h"

#include <openvdb/openvdb.h>

#include <string>

namespace caustic::bake {

// Writes `grids` and `meta` into the temporary file of `out` (not committed): the same file
// openvdb::io::File::write makes but for the UUID (contentUuid), through a stream whose every
// write is checked. Throws
// OutputError naming the path and the system's reason.
void writeVdb(StagedOutput& out, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta = openvdb::MetaMap());
// OpenVDB writes a random file UUID; writeVdb replaces it by this one, a name-based (version 5,
// SHA-1) UUID of every other byte of the file, so that the same grids and metadata give the same
// file (docs/grid-format.md, "Determinism").
std::string contentUuid(const std::string& fileBytes);
// The same, renamed into place at once.
void writeVdbFile(const std::string& path, const std::string& what, const openvdb::GridCPtrVec& grids,
                  const openvdb::MetaMap& meta = openvdb::MetaMap());

// Throws InputError "WHERE: ..." when a grid of `result` holds a NaN or an infinity: the count,
// the grid and the first such voxel (index and world position), and that nothing was written.
void checkFiniteGrids(const BakeResult& result, const std::string& where);

// Checks the grids (checkFiniteGrids, naming the scene) and writes the caustics file into the
// temporary file of `out`, not committed (docs/grid-format.md).
void writeCausticsVdb(const BakeResult& result, const Scene& scene, StagedOutput& out);

// Copies of the result's grids with their names, classes, units and descriptions
// (docs/grid-format.md), as written to the .vdb and the .nvdb.
openvdb::GridCPtrVec describedCausticGrids(const BakeResult& result);
// The file metadata of the caustics .vdb: units, versions, the scene (path, file name, hash, up
// axis, lights) and the bake settings.
openvdb::MetaMap causticsMetadata(const BakeResult& result, const Scene& scene);

}  // namespace caustic::bake
