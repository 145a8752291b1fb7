#include "input_file.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sys/stat.h>

namespace caustic {

std::string describeBytes(std::uintmax_t bytes) {
  const char* unit = "bytes";
  double value = double(bytes);
  if (bytes >= (std::uintmax_t(1) << 30)) value /= double(1 << 30), unit = "GiB";
  else if (bytes >= (std::uintmax_t(1) << 20)) value /= double(1 << 20), unit = "MiB";
  else if (bytes >= 1024) value /= 1024.0, unit = "KiB";
  char text[64];
  if (value == double(std::uintmax_t(value))) std::snprintf(text, sizeof text, "%.0f %s", value, unit);
  else std::snprintf(text, sizeof text, "%.1f %s", value, unit);
  return text;
}

std::string readInputFile(const std::string& path, std::uintmax_t maxBytes, const char* kind, const InputFileNaming& naming) {
  auto fail = [&](bool cannotOpen, const std::string& reason) {
    throw InputError(naming.namedAt, cannotOpen ? naming.cannotOpen : naming.refused, FileLoc{path}, reason);
  };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) fail(true, std::strerror(errno));
  if (S_ISDIR(st.st_mode)) fail(true, "is a directory");
  if (!S_ISREG(st.st_mode))
    fail(true, std::string("is not a regular file (a device, a FIFO or a socket); only regular files are read as ") + kind);
  const std::string limit = "over the " + describeBytes(maxBytes) + " limit for " + kind;
  if (std::uintmax_t(st.st_size) > maxBytes)
    fail(false, "is " + describeBytes(std::uintmax_t(st.st_size)) + ", " + limit);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(true, std::strerror(errno));
  // Read at most maxBytes + 1, whatever the size said (a file can grow, /proc files say 0).
  std::string text;
  text.resize(std::min<std::uintmax_t>(std::uintmax_t(st.st_size), maxBytes) + 1);
  size_t used = 0;
  while (in) {
    if (used == text.size()) {
      if (text.size() > maxBytes) break;
      text.resize(size_t(std::min<std::uintmax_t>(std::uintmax_t(text.size()) * 2, maxBytes + 1)));
    }
    in.read(&text[used], std::streamsize(text.size() - used));
    used += size_t(in.gcount());
  }
  if (in.bad()) fail(true, "read error");
  if (used > maxBytes) fail(false, "holds more than " + describeBytes(maxBytes) + ", " + limit);
  text.resize(used);
  return text;
}

}  // namespace caustic
