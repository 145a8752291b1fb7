#include "vdb_file_check.h"

#include "errors.h"
#include "input_file.h"

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <vector>

#include <sys/stat.h>

namespace caustic {
namespace {

constexpr int64_t kVdbMagic = 0x56444220;  // "VDB "
constexpr uint32_t kFirstCheckedVersion = 222;  // node-mask compression: the layout read here
constexpr uint32_t kGridInstancingVersion = 216;

// Reads little-endian fields, failing (ok() false) at the end of the file instead of reading on.
class Reader {
 public:
  Reader(std::ifstream& in, uint64_t size) : in_(in), size_(size) {}
  bool ok() const { return ok_; }
  uint64_t at() const { return at_; }
  template <typename T>
  T number() {
    T v{};
    if (!take(sizeof(T))) return v;
    in_.read(reinterpret_cast<char*>(&v), sizeof(T));
    if (!in_) ok_ = false;
    return v;
  }
  std::string text(uint64_t n) {
    if (!take(n)) return {};
    std::string s(n, '\0');
    in_.read(&s[0], std::streamsize(n));
    if (!in_) ok_ = false;
    return s;
  }
  std::string string() { return text(number<uint32_t>()); }
  void skip(uint64_t n) {
    if (!take(n)) return;
    in_.seekg(std::streamoff(at_));
  }
  void seek(uint64_t to) {
    if (!ok_ || to > size_) {
      ok_ = false;
      return;
    }
    at_ = to;
    in_.seekg(std::streamoff(to));
  }

 private:
  bool take(uint64_t n) {
    if (!ok_ || n > size_ - at_) return ok_ = false;
    at_ += n;
    return true;
  }
  std::ifstream& in_;
  uint64_t size_, at_ = 0;
  bool ok_ = true;
};

}  // namespace

std::string oneLine(const std::string& message) {
  std::string out;
  bool space = false;
  for (char c : message) {
    if (c == ' ' || c == '\n' || c == '\t' || c == '\r') {
      space = !out.empty();
      continue;
    }
    if (space) out += ' ';
    space = false;
    out += c;
  }
  return out;
}

void checkVdbFile(const std::string& path, const std::string& kind, const FileLoc& namedAt) {
  auto fail = [&](const std::string& message) { return InputError(namedAt, {}, FileLoc{path}, message); };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw fail("cannot open " + kind + ": " + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw fail("cannot open " + kind + ": is a directory");
  if (!S_ISREG(st.st_mode))
    throw fail("cannot open " + kind + ": is not a regular file (a device, a FIFO or a socket); only regular "
               "files are read");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw fail("cannot open " + kind + ": " + std::strerror(errno));
  const uint64_t size = uint64_t(st.st_size);
  Reader r(in, size);
  const std::string truncated = kind + " is truncated or not an OpenVDB file (" + std::to_string(size) + " bytes)";
  if (r.number<int64_t>() != kVdbMagic || !r.ok())
    throw fail("cannot open " + kind + ": not an OpenVDB file (no VDB magic number at the start)");
  const uint32_t version = r.number<uint32_t>();
  if (version < kFirstCheckedVersion) return;  // older layouts: OpenVDB reads them itself
  r.skip(8);  // library major, minor
  const bool hasGridOffsets = r.number<char>() != 0;
  if (!hasGridOffsets) return;  // a stream without offsets: nothing to compare
  r.skip(36);  // the UUID, as text
  const int32_t metaCount = r.number<int32_t>();
  if (!r.ok() || metaCount < 0) throw fail(truncated + ": the file's metadata is cut short");
  for (int32_t i = 0; i < metaCount && r.ok(); ++i) {
    r.skip(r.number<uint32_t>());  // name
    r.skip(r.number<uint32_t>());  // type
    r.skip(r.number<uint32_t>());  // value
  }
  const int32_t gridCount = r.number<int32_t>();
  if (!r.ok() || gridCount < 0) throw fail(truncated + ": the file's metadata is cut short");
  for (int32_t g = 0; g < gridCount; ++g) {
    const std::string name = r.string();
    r.skip(r.number<uint32_t>());                                     // type
    if (version >= kGridInstancingVersion) r.skip(r.number<uint32_t>());  // instance parent
    const int64_t gridPos = r.number<int64_t>(), blockPos = r.number<int64_t>(), endPos = r.number<int64_t>();
    if (!r.ok()) throw fail(truncated + ": the description of grid " + std::to_string(g) + " is cut short");
    const std::string grid = "grid '" + name.substr(0, 200) + "'";
    if (gridPos < 0 || blockPos < gridPos || endPos < blockPos || uint64_t(gridPos) < r.at())
      throw fail(kind + " is damaged: " + grid + " has impossible byte offsets");
    if (uint64_t(endPos) > size)
      throw fail(kind + " is truncated: " + grid + " ends at byte " + std::to_string(endPos) +
                 ", but the file has " + std::to_string(size) + " bytes");
    r.seek(uint64_t(endPos));
  }
}

}  // namespace caustic
