#include "atomic_write.h"

#include "errors.h"

#include <atomic>
#include <filesystem>
#include <unistd.h>

namespace caustic {

void writeAtomically(const std::string& pathString, const std::string& what,
                     const std::function<void(const std::string& temporaryPath)>& write) {
  namespace fs = std::filesystem;
  const fs::path path(pathString);
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw OutputError(pathString + ": cannot write " + what + ": folder '" + folder.string() + "' does not exist");
  if (fs::is_directory(path, ec))
    throw OutputError(pathString + ": cannot write " + what + ": a folder of that name exists");
  static std::atomic<unsigned> counter{0};
  const fs::path temp = folder / ("." + path.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                                  std::to_string(counter++) + path.extension().string());
  auto fail = [&](const std::string& message) {
    std::error_code ignored;
    fs::remove(temp, ignored);
    throw OutputError(pathString + ": cannot write " + what + ": " + message);
  };
  try {
    write(temp.string());
  } catch (const std::exception& e) {
    fail(e.what());
  }
  fs::rename(temp, path, ec);
  if (ec) fail("cannot rename temporary file '" + temp.string() + "': " + ec.message());
}

}  // namespace caustic
