// The one place input errors are formatted (errors.h).
#include "errors.h"

namespace caustic {
namespace {

// "A: B", skipping empty parts.
void append(std::string& out, const std::string& part) {
  if (part.empty()) return;
  if (!out.empty()) out += ": ";
  out += part;
}

std::string format(const FileLoc& namedAt, const std::string& heading, const FileLoc& loc, const std::string& message) {
  std::string out;
  if (namedAt.empty()) {
    append(out, toString(loc));
    append(out, heading);
  } else {
    append(out, toString(namedAt));
    append(out, heading);
    FileLoc inside = loc;
    if (!heading.empty()) inside.file.clear();  // the heading names the file
    append(out, toString(inside));
  }
  append(out, message);
  return out;
}

}  // namespace

std::string toString(const FileLoc& loc) {
  std::string out = loc.file;
  if (loc.line > 0) {
    if (out.empty()) {
      out = "line " + std::to_string(loc.line);
      if (loc.column > 0) out += ", column " + std::to_string(loc.column);
    } else {
      out += ":" + std::to_string(loc.line);
      if (loc.column > 0) out += ":" + std::to_string(loc.column);
    }
  }
  append(out, loc.pointer);
  return out;
}

InputError::InputError(FileLoc namedAt, std::string heading, FileLoc loc, std::string message)
    : std::runtime_error(format(namedAt, heading, loc, message)),
      namedAt_(std::move(namedAt)),
      heading_(std::move(heading)),
      loc_(std::move(loc)),
      message_(std::move(message)) {}

}  // namespace caustic
