// Cheap checks of an OpenVDB file before OpenVDB reads it (issue 31, items 7 and 9): OpenVDB
// opens anything (a FIFO blocks it), and reads a truncated file for tens of seconds and gigabytes
// before it gives up, with a message of its own that names no file.
#pragma once
#include "errors.h"

#include <string>

namespace caustic {

// Throws InputError "PATH: cannot open KIND: ..." unless `path` is a regular file whose header
// and grid descriptors (OpenVDB's file format: magic number, version, metadata, then per grid its
// name, type and the byte offsets where it starts and ends) are whole and every grid ends within
// the file: "PATH: KIND is truncated: grid 'NAME' ends at byte N, but the file has M bytes".
// Files of format versions before 222 (OpenVDB 3) are left to OpenVDB. `kind`: "density grid
// file", "caustics file". With `namedAt` (the key that names the file) the error is placed there
// too: "SCENE: /media/0/density/file: PATH: cannot open density grid file: ...".
void checkVdbFile(const std::string& path, const std::string& kind, const FileLoc& namedAt = {});

// An exception's message on one line with single spaces (OpenVDB's run over lines and columns).
std::string oneLine(const std::string& message);

}  // namespace caustic
