// Writing an output file so that a failure leaves nothing behind: the content goes to a
// temporary file beside the target (same folder and extension, so format-by-extension writers
// such as OpenImageIO pick the same format), which is renamed into place only when complete.
#pragma once
#include <functional>
#include <string>

namespace caustic {

// Calls `write(temporaryPath)`, then renames the temporary file to `path`. On any failure the
// temporary file is removed and an OutputError naming `path` (and `what`, e.g. "image") is
// thrown; exceptions from `write` are rethrown as OutputError with their message.
void writeAtomically(const std::string& path, const std::string& what,
                     const std::function<void(const std::string& temporaryPath)>& write);

}  // namespace caustic
