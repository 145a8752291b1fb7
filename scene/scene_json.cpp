// Scene JSON loading and validation; the format (versions 1 to 3) is documented in docs/scene-format.md.
//
// Every error is an InputError that names the file and the place, and unknown keys are errors,
// never ignored (pbrt-v4 src/pbrt/paramdict.cpp, Mitsuba 3 src/core/xml.cpp):
//   FILE:LINE:COL: malformed JSON: <what>
//   FILE: /json/pointer: expected <what>, got <value>
//   FILE: /json/pointer: unknown key "k" in <object>; allowed keys: a, b, c
// Shapes come out as the scene model wants them: spheres and disks analytic in object space with
// their transform, quads, boxes and OBJ meshes as world-space triangle meshes.
#include "scene_json.h"

#include "density_field.h"

#include "input_file.h"

#include "errors.h"
#include "mesh_obj.h"
#include "voxel_index_range.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <utility>

namespace caustic {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using Pointer = Json::json_pointer;
using Check = bool (*)(double);

// Tolerances, relative so that they do not depend on the scene's unit of length.
constexpr double kSingularDeterminant = 1e-12;  // |det A| <= this * (max |a_ij|)^3: singular
constexpr double kParallelSine = 1e-9;          // camera up parallel to the view direction
constexpr int kMaxImageSize = 32768;            // camera width and height
constexpr int kMaxLightImageResolution = 4096;
constexpr int kMaxSpecularEvents = 64;
constexpr int kMaxWavelengthSamples = 64;  // bake.wavelengths.samples
constexpr int kMaxEyeDepth = 64;
constexpr int kMaxSamplesPerPixel = 65536;
constexpr std::size_t kMaxDescribedChars = 60;  // "got ..." is cut after this many bytes
constexpr std::size_t kMaxNamedChars = 80;      // a key, name or token quoted in a message
constexpr std::size_t kMaxPointerChars = 200;   // a JSON pointer in a message
// Arrays and objects nested deeper than this are refused while parsing (a scene needs 6: the
// scene, shapes, a shape, its transform, rotate, axis), so that no recursive walk of the document
// (a message describing a value, a destructor) can exhaust the stack.
constexpr std::size_t kMaxNestingDepth = 64;
// Radiometric inputs (W/sr, colour weights, background radiance) are refused above this: the
// grids and images store 32-bit floats (at most about 3.4e38), and the light's intensity times
// its colour is bounded by this so that the inverse-square law and focusing have 8 orders of
// magnitude of room before a stored value overflows to infinity.
constexpr double kMaxRadiometric = 1e30;
// kMinVoxelSize (scene.h): OpenVDB's transform refuses smaller voxels.
// Voxel indices must stay within OpenVDB's index range: voxel_index_range.h.
// Distances given in voxels (narrow band, receiver extension): beyond this they only overflow
// the voxel index arithmetic.
constexpr double kMaxVoxelsSetting = 1e6;

bool anyNumber(double) { return true; }
bool nonNegative(double x) { return x >= 0.0; }
bool positive(double x) { return x > 0.0; }
bool unitInterval(double x) { return x >= 0.0 && x <= 1.0; }
bool openUnitInterval(double x) { return x > 0.0 && x <= 1.0; }  // (0, 1]: an attenuation colour of 0 would be infinite absorption
bool nonZero(double x) { return x != 0.0; }

// `s` cut to at most `limit` bytes at a UTF-8 boundary, "..." marking the cut.
std::string cutText(const std::string& s, std::size_t limit) {
  if (s.size() <= limit) return s;
  std::size_t cut = limit > 3 ? limit - 3 : 0;
  while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;  // UTF-8 boundary
  return s.substr(0, cut) + "...";
}

std::string pointerText(const Pointer& p) {
  const std::string s = p.to_string();
  return s.empty() ? "/" : cutText(s, kMaxPointerChars);
}

// Appends the compact JSON text of `v` to `out`, stopping soon after `out` passes `limit` bytes:
// a value of any size costs O(limit) (a plain dump() would serialize all of it first).
void describeInto(const Json& v, std::string& out, std::size_t limit) {
  if (out.size() > limit) return;
  auto quoted = [&](const std::string& text) {
    out += Json(text.substr(0, limit + 1)).dump(-1, ' ', false, Json::error_handler_t::replace);
  };
  if (v.is_array()) {
    out += '[';
    bool first = true;
    for (const Json& element : v) {
      if (out.size() > limit) return;
      if (!first) out += ',';
      first = false;
      describeInto(element, out, limit);
    }
    out += ']';
  } else if (v.is_object()) {
    out += '{';
    bool first = true;
    for (auto it = v.begin(); it != v.end(); ++it) {
      if (out.size() > limit) return;
      if (!first) out += ',';
      first = false;
      quoted(it.key());
      out += ':';
      describeInto(it.value(), out, limit);
    }
    out += '}';
  } else if (v.is_string()) {
    quoted(v.get_ref<const std::string&>());
  } else {
    out += v.dump(-1, ' ', false, Json::error_handler_t::replace);
  }
}

std::string describe(const Json& v) {
  std::string s;
  describeInto(v, s, kMaxDescribedChars);
  return cutText(s, kMaxDescribedChars);
}

std::string describe(const Vec3& v) {
  std::ostringstream out;
  out.precision(17);
  out << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return out.str();
}

std::string joinKeys(const std::vector<std::string>& keys, const char* quote = "") {
  std::string s;
  for (const std::string& k : keys) s += (s.empty() ? "" : ", ") + (quote + k + quote);
  return s;
}

// Edits (insert, delete, substitute, swap neighbours) between a and b: optimal string alignment.
std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[a.size()][b.size()];
}

// Produces the error messages; knows the file name.
class JsonReader {
 public:
  explicit JsonReader(std::string file) : file_(std::move(file)) {}
  const std::string& file() const { return file_; }
  FileLoc loc(const Pointer& at) const { return FileLoc{file_, pointerText(at)}; }

  [[noreturn]] void fail(const Pointer& at, const std::string& message) const {
    throw InputError(loc(at), cutText(message, 2000));
  }
  [[noreturn]] void expected(const Pointer& at, const std::string& what, const std::string& got) const {
    fail(at, "expected " + what + ", got " + got);
  }

 private:
  std::string file_;
};

// A value in the document (or a missing key) with its JSON pointer. Every accessor validates and
// names the place on error.
class Value {
 public:
  Value(const JsonReader& reader, const Json* json, Pointer pointer)
      : reader_(&reader), json_(json), pointer_(std::move(pointer)) {}

  bool present() const { return json_ != nullptr; }
  const Json& json() const { return *json_; }
  const Pointer& pointer() const { return pointer_; }
  FileLoc loc() const { return reader_->loc(pointer_); }

  [[noreturn]] void fail(const std::string& message) const { reader_->fail(pointer_, message); }
  [[noreturn]] void expected(const std::string& what) const {
    reader_->expected(pointer_, what, present() ? describe(*json_) : "nothing (this key is required)");
  }
  [[noreturn]] void expected(const std::string& what, const std::string& got) const {
    reader_->expected(pointer_, what, got);
  }

  // A member of this object (call object() first); not present() when the key is absent.
  Value operator[](const std::string& key) const {
    const auto it = json_->find(key);
    return Value(*reader_, it == json_->end() ? nullptr : &*it, pointer_ / key);
  }
  Value operator[](std::size_t index) const { return Value(*reader_, &json_->at(index), pointer_ / index); }

  // Requires an object (`what` names it) whose keys are all in `allowed`.
  void object(const std::string& what, const std::vector<std::string>& allowed) const {
    if (!present() || !json_->is_object()) expected(what + " (a JSON object)");
    for (const auto& item : json_->items()) {
      const std::string& key = item.key();
      if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
      std::string hint;
      for (const std::string& candidate : allowed) {
        const std::size_t maxEdits = std::max<std::size_t>(1, candidate.size() / 4);
        if (key.size() > candidate.size() + maxEdits) continue;  // too long to be a typo (and to compare)
        if (editDistance(key, candidate) <= maxEdits) {
          hint = " (did you mean \"" + candidate + "\"?)";
          break;
        }
      }
      reader_->fail(pointer_ / key, "unknown key \"" + cutText(key, kMaxNamedChars) + "\" in " + what + hint +
                                        "; allowed keys: " + joinKeys(allowed));
    }
  }

  // Requires an array with at least `minSize` elements.
  std::size_t array(const std::string& what, std::size_t minSize = 0) const {
    if (!present() || !json_->is_array() || json_->size() < minSize) expected(what);
    return json_->size();
  }

  // A finite number passing `ok`.
  double number(const std::string& what, Check ok = anyNumber) const {
    if (!present() || !json_->is_number()) expected(what);
    const double x = json_->get<double>();
    if (!std::isfinite(x) || !ok(x)) expected(what);
    return x;
  }

  // An integer in lo..hi (a number with an integral value, so 512.0 is accepted).
  int integer(int lo, int hi) const {
    const std::string what = "an integer in " + std::to_string(lo) + ".." + std::to_string(hi);
    const double x = number(what);
    if (x != std::floor(x) || x < lo || x > hi) expected(what);
    return static_cast<int>(x);
  }

  std::string string(const std::string& what) const {
    if (!present() || !json_->is_string()) expected(what);
    return json_->get<std::string>();
  }

  std::string oneOf(const std::string& what, const std::vector<std::string>& options) const {
    const std::string full = what + " (one of " + joinKeys(options, "\"") + ")";
    const std::string s = string(full);
    if (std::find(options.begin(), options.end(), s) == options.end()) expected(full);
    return s;
  }

  // An array of 3 numbers, each passing `ok` (checked at the element's own pointer).
  Vec3 vec3(const std::string& what, const std::string& elementWhat, Check ok = anyNumber) const {
    if (!present() || !json_->is_array() || json_->size() != 3) expected(what);
    Vec3 v;
    for (std::size_t i = 0; i < 3; ++i) v[int(i)] = (*this)[i].number(elementWhat, ok);
    return v;
  }
  Vec3 point() const { return vec3("an [x, y, z] array of 3 numbers", "a finite number"); }
  Vec3 direction() const {
    const Vec3 v = vec3("an [x, y, z] array of 3 numbers, not all zero", "a finite number");
    if (!(v.length() > 0.0) || !std::isfinite(v.length())) expected("a non-zero, finite [x, y, z] vector");
    return v;
  }
  Rgb colour(Check ok, const std::string& range) const {
    return rgbFromVec3(vec3("an [r, g, b] array of 3 numbers " + range, "a number " + range, ok));
  }

 private:
  const JsonReader* reader_;
  const Json* json_;
  Pointer pointer_;
};

// ---------------------------------------------------------------------------------------------
// Parsing with positions

// Follows the parser so that a duplicate key, or a number too large for a double, can be reported
// with its JSON pointer: nlohmann::json keeps the last of two equal keys silently and reports a
// number overflow without a position.
class ParseTracker {
 public:
  struct DuplicateKey {
    Pointer at;
    std::string key;
  };
  struct TooDeep {
    Pointer at;
  };

  bool onEvent(Json::parse_event_t event, const Json& parsed) {
    switch (event) {
      case Json::parse_event_t::object_start:
      case Json::parse_event_t::array_start:
        if (frames_.size() >= kMaxNestingDepth) throw TooDeep{current()};
        frames_.push_back({event == Json::parse_event_t::array_start, 0, {}, {}});
        break;
      case Json::parse_event_t::key: {
        Frame& frame = frames_.back();
        frame.key = parsed.get<std::string>();
        if (!frame.keys.insert(frame.key).second) throw DuplicateKey{current(), frame.key};
        break;
      }
      case Json::parse_event_t::object_end:
      case Json::parse_event_t::array_end:
        frames_.pop_back();
        elementDone();
        break;
      case Json::parse_event_t::value: elementDone(); break;
    }
    return true;
  }
  // The pointer of the value being read.
  Pointer current() const {
    Pointer p;
    for (const Frame& f : frames_) p = f.array ? p / f.index : p / f.key;
    return p;
  }

 private:
  struct Frame {
    bool array;
    std::size_t index;
    std::string key;
    std::set<std::string> keys;
  };
  void elementDone() {
    if (!frames_.empty() && frames_.back().array) ++frames_.back().index;
  }
  std::vector<Frame> frames_;
};

// 1-based line and column (in UTF-8 code points) of nlohmann's parse_error::byte, which is the
// 1-based index of the last character read (size + 1 at the end of the input).
std::pair<std::size_t, std::size_t> lineAndColumn(const std::string& text, std::size_t byte) {
  std::size_t end = std::min(byte > 0 ? byte - 1 : 0, text.size());
  while (end > 0 && end < text.size() && (static_cast<unsigned char>(text[end]) & 0xC0) == 0x80) --end;
  std::size_t line = 1, column = 1;
  for (std::size_t i = 0; i < end; ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else if ((static_cast<unsigned char>(text[i]) & 0xC0) != 0x80) {
      ++column;
    }
  }
  return {line, column};
}

// "[json.exception.parse_error.101] parse error at line 1, column 9: syntax error ..." -> "syntax error ...",
// with the text the lexer last read ("last read: '...'", which can be a whole long string) cut.
std::string parseErrorDetail(std::string what) {
  const std::size_t bracket = what.find("] ");
  if (what.rfind("[json.exception.", 0) == 0 && bracket != std::string::npos) what = what.substr(bracket + 2);
  const std::size_t colon = what.find(": ");
  if (what.rfind("parse error", 0) == 0 && colon != std::string::npos) what = what.substr(colon + 2);
  const std::string lastRead = "last read: '";
  const std::size_t open = what.find(lastRead);
  if (open != std::string::npos) {
    const std::size_t begin = open + lastRead.size();
    std::size_t end = what.rfind("'; expected");
    if (end == std::string::npos || end < begin) end = what.rfind('\'');
    if (end != std::string::npos && end >= begin)
      what = what.substr(0, begin) + cutText(what.substr(begin, end - begin), kMaxNamedChars) + what.substr(end);
  }
  return cutText(what, 1000);
}

Json parseJson(const std::string& text, const JsonReader& reader) {
  // nlohmann's lexer takes a NUL byte for the end of the input ("unexpected end of input"): name it.
  if (const std::size_t nul = text.find('\0'); nul != std::string::npos) {
    const auto [line, column] = lineAndColumn(text, nul + 1);  // as the parser counts: bytes read
    throw InputError(FileLoc{reader.file(), "", int(line), int(column)},
                     "malformed JSON: a NUL byte (\\0) at byte offset " + std::to_string(nul) + "; a scene file is UTF-8 text");
  }
  ParseTracker tracker;
  try {
    return Json::parse(text, [&tracker](int, Json::parse_event_t event, Json& parsed) {
      return tracker.onEvent(event, parsed);
    });
  } catch (const Json::parse_error& e) {
    const auto [line, column] = lineAndColumn(text, e.byte);
    throw InputError(FileLoc{reader.file(), "", int(line), int(column)}, "malformed JSON: " + parseErrorDetail(e.what()));
  } catch (const ParseTracker::DuplicateKey& d) {
    reader.fail(d.at, "duplicate key \"" + cutText(d.key, kMaxNamedChars) + "\" (each key may appear once per object)");
  } catch (const ParseTracker::TooDeep& d) {
    reader.fail(d.at, "arrays and objects nested deeper than " + std::to_string(kMaxNestingDepth) +
                          " levels (a scene needs at most 6)");
  } catch (const Json::out_of_range& e) {  // 406: "number overflow parsing '1e999'"
    const std::string what = e.what();
    const std::size_t open = what.find('\''), close = what.rfind('\'');
    const std::string token = open < close ? cutText(what.substr(open + 1, close - open - 1), kMaxNamedChars) : "a number";
    reader.expected(tracker.current(), "a finite number", token + " (too large for a double)");
  } catch (const Json::exception& e) {
    throw InputError(FileLoc{reader.file()}, "malformed JSON: " + parseErrorDetail(e.what()));
  }
}

// ---------------------------------------------------------------------------------------------
// Transforms

// An affine map in the usual column-vector convention: p' = a p + t.
struct Affine {
  double a[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  double t[3] = {0, 0, 0};
};

Affine operator*(const Affine& l, const Affine& r) {  // apply r first, then l
  Affine m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      m.a[i][j] = l.a[i][0] * r.a[0][j] + l.a[i][1] * r.a[1][j] + l.a[i][2] * r.a[2][j];
    }
    m.t[i] = l.a[i][0] * r.t[0] + l.a[i][1] * r.t[1] + l.a[i][2] * r.t[2] + l.t[i];
  }
  return m;
}

// OpenVDB's row-vector form (p' = p * M, translation in the last row) is the transpose.
Mat4 toMat4(const Affine& m) {
  return Mat4(m.a[0][0], m.a[1][0], m.a[2][0], 0.0,  //
              m.a[0][1], m.a[1][1], m.a[2][1], 0.0,  //
              m.a[0][2], m.a[1][2], m.a[2][2], 0.0,  //
              m.t[0], m.t[1], m.t[2], 1.0);
}

struct Transform {
  Mat4 objectToWorld = Mat4::identity();
  Mat4 worldToObject = Mat4::identity();
  double determinant = 1.0;  // of the linear part; < 0 flips handedness
};

// Rotation by `degrees` about unit `axis` (right-handed), Rodrigues' formula. Multiples of 90
// degrees are exact, so rotated boxes stay exactly axis-aligned.
Affine rotation(const Vec3& axis, double degrees) {
  const double turn = std::fmod(degrees, 360.0);
  double c, s;
  if (std::fmod(turn, 90.0) == 0.0) {
    const int quarter = (static_cast<int>(turn / 90.0) % 4 + 4) % 4;
    const double cs[4][2] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
    c = cs[quarter][0];
    s = cs[quarter][1];
  } else {
    const double radians = turn * M_PI / 180.0;
    c = std::cos(radians);
    s = std::sin(radians);
  }
  const Vec3 k = normalized(axis);
  const double cross[3][3] = {{0, -k.z(), k.y()}, {k.z(), 0, -k.x()}, {-k.y(), k.x(), 0}};
  Affine r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r.a[i][j] = (i == j ? c : 0.0) + s * cross[i][j] + (1.0 - c) * k[i] * k[j];
  }
  return r;
}

Affine parseMatrix(const Value& v) {
  v.array("an array of 16 numbers (a row-major 4x4 affine matrix, last row 0 0 0 1)");
  if (v.json().size() != 16) v.expected("an array of 16 numbers (a row-major 4x4 affine matrix, last row 0 0 0 1)");
  Affine m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m.a[i][j] = v[std::size_t(4 * i + j)].number("a finite number");
    m.t[i] = v[std::size_t(4 * i + 3)].number("a finite number");
  }
  const double lastRow[4] = {0, 0, 0, 1};
  for (int j = 0; j < 4; ++j) {
    const Value e = v[std::size_t(12 + j)];
    if (e.number("a finite number") != lastRow[j]) {
      e.expected(std::string(j < 3 ? "0" : "1") + " (the last row of an affine matrix is 0 0 0 1)");
    }
  }
  return m;
}

Transform parseTransform(const Value& v) {
  v.object("a transform", {"translate", "rotate", "scale", "matrix"});
  Affine m;
  if (v["matrix"].present()) {
    for (const char* key : {"translate", "rotate", "scale"}) {
      if (v[key].present()) v[key].fail("\"matrix\" cannot be combined with translate, rotate or scale");
    }
    m = parseMatrix(v["matrix"]);
  } else {
    Affine scale, rotate, translate;
    if (const Value s = v["scale"]; s.present()) {
      const Vec3 factors = s.json().is_array()
                               ? s.vec3("a non-zero number or an array of 3 non-zero numbers", "a non-zero number", nonZero)
                               : Vec3(s.number("a non-zero number or an array of 3 non-zero numbers", nonZero));
      for (int i = 0; i < 3; ++i) scale.a[i][i] = factors[i];
    }
    if (const Value r = v["rotate"]; r.present()) {
      r.object("a rotation", {"axis", "degrees"});
      const Vec3 axis = r["axis"].direction();
      rotate = rotation(axis, r["degrees"].number("a finite number (degrees)"));
    }
    if (const Value t = v["translate"]; t.present()) {
      const Vec3 d = t.point();
      for (int i = 0; i < 3; ++i) translate.t[i] = d[i];
    }
    m = translate * rotate * scale;
  }
  // Singular or overflowing transforms are rejected here; the vertices are checked again later.
  double largest = 0.0;
  for (const auto& row : m.a) for (double x : row) largest = std::max(largest, std::abs(x));
  Transform xf;
  xf.objectToWorld = toMat4(m);
  xf.determinant = xf.objectToWorld.det();
  if (!std::isfinite(xf.determinant) || !std::isfinite(largest) ||
      !(std::abs(xf.determinant) > kSingularDeterminant * largest * largest * largest)) {
    std::ostringstream det;
    det << xf.determinant;
    v.expected("an invertible transform with a finite determinant", "a determinant of " + det.str());
  }
  xf.worldToObject = xf.objectToWorld.inverse();
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      if (!std::isfinite(xf.worldToObject(i, j)) || !std::isfinite(xf.objectToWorld(i, j))) {
        v.fail("expected an invertible transform with finite entries, got one whose inverse overflows");
      }
    }
  }
  return xf;
}


// ---------------------------------------------------------------------------------------------
// Shapes

// Moves an object-space mesh to world space: positions by objectToWorld, normals by the inverse
// transpose (renormalised), and the winding reversed when the transform flips handedness so that
// the geometric normal (by winding) stays on the same side of the surface as before. Zero-area
// triangles are then dropped and counted, and vertices no triangle uses are removed.
void meshToWorld(TriangleMesh& mesh, const Transform& xf, const Value& where) {
  const std::string finite = "geometry that stays finite in world space";
  for (Vec3& p : mesh.positions) {
    p = xf.objectToWorld.transform(p);
    if (!isFinite(p)) where.expected(finite, "a non-finite vertex after the transform");
  }
  if (!mesh.normals.empty()) {
    const Mat4 normalToWorld = xf.worldToObject.transpose();
    for (Vec3& n : mesh.normals) {
      const Vec3 w = normalToWorld.transform3x3(n);
      const double length = w.length();
      if (!(length > 0.0) || !std::isfinite(length)) where.expected(finite, "a degenerate vertex normal after the transform");
      n = w / length;
    }
  }
  if (xf.determinant < 0.0) {
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  }

  if (!dropDegenerateTriangles(mesh)) where.expected(finite, "a triangle whose area overflows");
}

// The parallelogram corner + a*edge1 + b*edge2, a, b in [0, 1]; geometric normal edge1 x edge2.
TriangleMesh quadMesh(const Vec3& corner, const Vec3& edge1, const Vec3& edge2) {
  TriangleMesh m;
  m.positions = {corner, corner + edge1, corner + edge1 + edge2, corner + edge2};
  m.uvs = {{0.0, 0.0}, {1.0, 0.0}, {1.0, 1.0}, {0.0, 1.0}};  // (a, b)
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

// 8 shared corners (corner c has x from bit 0, y from bit 1, z from bit 2), 12 triangles wound
// counter-clockwise seen from outside, so the geometric normals point outwards.
TriangleMesh boxMesh(const Vec3& lo, const Vec3& hi) {
  TriangleMesh m;
  for (int c = 0; c < 8; ++c) {
    m.positions.emplace_back(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
  }
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;  // e_u x e_v = e_axis
    for (int side = 0; side < 2; ++side) {
      auto corner = [&](int du, int dv) { return uint32_t((side << axis) | (du << u) | (dv << v)); };
      const std::array<uint32_t, 4> q = side == 1
          ? std::array<uint32_t, 4>{corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)}   // normal +axis
          : std::array<uint32_t, 4>{corner(0, 0), corner(0, 1), corner(1, 1), corner(1, 0)};  // normal -axis
      m.triangles.push_back({q[0], q[1], q[2]});
      m.triangles.push_back({q[0], q[2], q[3]});
    }
  }
  return m;
}

// The index of the medium a "medium" key names.
int lookupMedium(const Value& v, const std::map<std::string, int>& mediumIndex) {
  const std::string name = v.string("the name of a medium (a string)");
  const auto found = mediumIndex.find(name);
  if (found == mediumIndex.end()) {
    std::vector<std::string> names;
    for (const auto& [n, i] : mediumIndex) names.push_back(n);
    v.expected(names.empty() ? "the name of a medium (none are defined in /media)"
                             : "the name of a medium (one of " + joinKeys(names, "\"") + ")");
  }
  return found->second;
}

// Coefficients up to 1e6 per scene unit: a mean free path of a millionth of the scene unit is
// already opaque at any voxel size the loader takes.
bool coefficientRange(double x) { return x >= 0.0 && x <= 1e6; }
bool anisotropyRange(double x) { return x > -1.0 && x < 1.0; }

// The most quadrature steps a ray takes across a density grid's bounds (their diagonal / step):
// the default step of half a voxel allows a grid of some 50000 voxels along its diagonal.
constexpr double kMaxDensityStepsAcross = 1e5;

// A heterogeneous medium's density grid (scene/density_field.h): {"file", "grid", "scale",
// "transform", "step"}; the file relative to the scene file's folder.
void parseDensity(const Value& v, const fs::path& baseDir, Medium& m) {
  v.object("a density grid", {"file", "grid", "scale", "transform", "step"});
  const std::string fileWhat = "an OpenVDB file path (relative to the scene file's folder)";
  const std::string name = v["file"].string(fileWhat);
  if (name.empty()) v["file"].expected(fileWhat);
  const std::string gridName = v["grid"].present() ? v["grid"].string("a grid name (a string)") : "density";
  const double scale = v["scale"].present() ? v["scale"].number("a number > 0 (density multiplier)", positive) : 1.0;
  const Transform xf = v["transform"].present() ? parseTransform(v["transform"]) : Transform{};
  const fs::path resolved = (baseDir / name).lexically_normal();
  const openvdb::FloatGrid::Ptr grid = readDensityGrid(resolved.string(), gridName, v["file"].loc());
  m.density = std::make_shared<const DensityField>(grid, xf.objectToWorld, scale, resolved.string());
  m.densityStep = v["step"].present() ? v["step"].number("a quadrature step > 0 (scene units)", positive)
                                      : 0.5 * m.density->voxelSize();
  if (!(m.densityStep > 0.0) || !std::isfinite(m.densityStep)) v.expected("a density grid with a finite, non-zero voxel size");
  // Every ray through the grid takes (its length inside) / step samples: a step of 1e-9 ran for
  // minutes without progress. The grid's diagonal over the step is held to kMaxDensityStepsAcross.
  const double across = (m.density->boundsMax() - m.density->boundsMin()).length();
  if (std::isfinite(across) && across / m.densityStep > kMaxDensityStepsAcross) {
    std::ostringstream msg;
    msg.precision(6);
    msg << "a step >= " << across / kMaxDensityStepsAcross << " (the density grid is " << across
        << " across, and a ray through it may take at most " << kMaxDensityStepsAcross << " steps)";
    std::ostringstream got;
    got.precision(6);
    got << m.densityStep;
    v["step"].present() ? v["step"].expected(msg.str(), got.str())
                        : v["file"].expected("a density grid whose default step (half a voxel) " + msg.str(), got.str());
  }
}

Medium parseMedium(const Value& v, const fs::path& baseDir) {
  v.object("a medium", {"name", "sigma_a", "sigma_s", "g", "density"});
  Medium m;
  const std::string nameWhat = "a medium name (a non-empty string)";
  m.name = v["name"].string(nameWhat);
  if (m.name.empty()) v["name"].expected(nameWhat);
  const std::string range = "in [0, 1e6] (1/scene unit)";
  // One number for every band, or [r, g, b].
  auto coefficient = [&](const Value& c) {
    return c.json().is_number() ? Rgb(c.number("a number " + range, coefficientRange)) : c.colour(coefficientRange, range);
  };
  if (v["sigma_a"].present()) m.absorption = coefficient(v["sigma_a"]);
  if (v["sigma_s"].present()) m.scattering = coefficient(v["sigma_s"]);
  if (v["g"].present()) m.g = v["g"].number("a Henyey-Greenstein anisotropy in (-1, 1)", anisotropyRange);
  if (v["density"].present()) parseDensity(v["density"], baseDir, m);
  if (m.absorption == Rgb(0.0) && m.scattering == Rgb(0.0))
    v.expected("a medium with sigma_a or sigma_s > 0 in some band", "neither given, or both zero");
  if (m.density) {
    // The extinction the bake meets is sigma_t times the density: held to sigma_t's own range
    // before any work (issue 31: a scale of 1e300 was refused only after the bake, naming the
    // light intensities).
    const Rgb sigmaT = m.absorption + m.scattering;
    const double peak = maxComponent(sigmaT) * m.density->maxDensity();
    if (!(peak <= 1e6)) {
      std::ostringstream got;
      got << "a largest extinction sigma_t x density of " << peak << " (density up to " << m.density->maxDensity()
          << " after the scale)";
      v["density"]["scale"].present() ? v["density"]["scale"].expected("a scale that keeps sigma_t x density " + range, got.str())
                                      : v["density"].expected("a density grid that keeps sigma_t x density " + range, got.str());
    }
  }
  return m;
}

struct ShapeContext {
  const std::map<std::string, int>& materialIndex;
  const std::map<std::string, int>& mediumIndex;
  const std::vector<Material>& materials;
  fs::path baseDir;  // mesh files are relative to the scene file's folder
  std::vector<std::string>* inputFiles;  // each mesh file read is added
};

const std::vector<std::string> kShapeTypes = {"sphere", "disk", "quad", "box", "mesh"};

std::vector<std::string> shapeKeys(const std::string& type) {
  std::vector<std::string> keys = {"name", "type", "material", "medium", "transform"};
  const std::map<std::string, std::vector<std::string>> extra = {
      {"sphere", {"center", "radius"}}, {"disk", {"center", "normal", "radius"}},
      {"quad", {"corner", "edge1", "edge2"}}, {"box", {"min", "max"}}, {"mesh", {"file"}}};
  for (const std::string& t : kShapeTypes) {
    if (type.empty() || type == t) {
      for (const std::string& k : extra.at(t)) {
        if (std::find(keys.begin(), keys.end(), k) == keys.end()) keys.push_back(k);
      }
    }
  }
  return keys;
}

Shape parseShape(const Value& v, std::size_t index, const ShapeContext& context) {
  v.object("a shape", shapeKeys(""));  // typos first, with a hint
  const std::string type = v["type"].oneOf("a shape type", kShapeTypes);
  v.object("a " + type + " shape", shapeKeys(type));

  Shape shape;
  shape.name = v["name"].present() ? v["name"].string("a string") : "shape" + std::to_string(index);
  const Value material = v["material"];
  const std::string materialName = material.string("the name of a material (a string)");
  const auto found = context.materialIndex.find(materialName);
  if (found == context.materialIndex.end()) {
    std::vector<std::string> names;
    for (const auto& [name, i] : context.materialIndex) names.push_back(name);
    material.expected(names.empty() ? "the name of a material (none are defined in /materials)"
                                    : "the name of a material (one of " + joinKeys(names, "\"") + ")");
  }
  shape.material = found->second;
  if (const Value medium = v["medium"]; medium.present()) {
    shape.medium = lookupMedium(medium, context.mediumIndex);
    if (type == "disk" || type == "quad") medium.fail("a " + type + " has no inside to fill: a medium needs a sphere, box or closed mesh");
    if (context.materials[size_t(shape.material)].kind != MaterialKind::Dielectric)
      medium.fail("a medium fills the inside of a closed dielectric or interface shape; material \"" + materialName +
                  "\" is not one");
    if (context.materials[size_t(shape.material)].absorbs())
      medium.fail("material \"" + materialName +
                  "\" is absorbing glass (attenuation_colour): give the absorption in the medium instead, not both");
  }

  const Transform xf = v["transform"].present() ? parseTransform(v["transform"]) : Transform{};
  shape.objectToWorld = xf.objectToWorld;
  shape.worldToObject = xf.worldToObject;

  const std::string radiusWhat = "a number > 0 (world units before the transform)";
  if (type == "sphere" || type == "disk") {
    shape.kind = type == "sphere" ? ShapeKind::Sphere : ShapeKind::Disk;
    shape.center = v["center"].point();
    if (type == "disk") shape.normal = normalized(v["normal"].direction());
    shape.radius = v["radius"].number(radiusWhat, positive);
    const Bounds b = worldBounds(shape);
    if (!isFinite(b.min) || !isFinite(b.max)) {
      v.expected("geometry that stays finite in world space", "non-finite bounds after the transform");
    }
    return shape;
  }

  shape.kind = ShapeKind::TriangleMesh;
  if (type == "quad") {
    const Vec3 corner = v["corner"].point();
    const Vec3 edge1 = v["edge1"].point(), edge2 = v["edge2"].point();
    const double twiceArea = edge1.cross(edge2).length();
    if (!std::isfinite(twiceArea) || !(twiceArea > kDegenerateTriangleArea * edge1.length() * edge2.length())) {
      v.expected("a quad of non-zero, finite area (edge1 x edge2 != 0)",
                 "edge1 = " + describe(edge1) + ", edge2 = " + describe(edge2));
    }
    shape.mesh = quadMesh(corner, edge1, edge2);
  } else if (type == "box") {
    const Vec3 lo = v["min"].point(), hi = v["max"].point();
    if (!(hi.x() > lo.x() && hi.y() > lo.y() && hi.z() > lo.z())) {
      v["max"].expected("a point greater than \"min\" in every component", describe(hi) + " with min " + describe(lo));
    }
    shape.mesh = boxMesh(lo, hi);
  } else {  // mesh
    const Value file = v["file"];
    const std::string name = file.string("an OBJ file path (relative to the scene file's folder)");
    if (name.empty()) file.expected("an OBJ file path (relative to the scene file's folder)");
    std::error_code ec;
    fs::path resolved = fs::absolute(context.baseDir / name, ec);
    if (ec) resolved = context.baseDir / name;
    resolved = resolved.lexically_normal();
    context.inputFiles->push_back(resolved.string());
    shape.mesh = loadObjMesh(resolved.string(), ObjNaming{file.loc(), name});
  }
  const std::size_t loaded = shape.mesh.triangles.size();
  meshToWorld(shape.mesh, xf, v);
  if (shape.mesh.triangles.empty()) {
    v.expected("a mesh with at least one triangle of non-zero area",
               std::to_string(loaded) + " triangles, all of zero area");
  }
  return shape;
}

// ---------------------------------------------------------------------------------------------
// Lights, materials, camera, settings

// "a number in [0, 1e30] (UNITS; ...)": the representable range of radiometric inputs.
std::string radiometricRange(const std::string& units) {
  return "a number in [0, 1e+30] (" + units +
         "; the grids and images store 32-bit floats, at most about 3.4e38, and larger inputs overflow to infinity)";
}

// Spot cone angles, degrees in [0, 90] (glTF KHR_lights_punctual's range: 0 <= inner < outer <= pi/2).
bool rightAngleOrLess(double x) { return x >= 0.0 && x <= 90.0; }
double coneAngle(const Value& v) { return v.number("an angle in degrees in [0, 90]", rightAngleOrLess) * M_PI / 180.0; }

// A light's spectrum (scene/spectrum.h): {"blackbody": kelvin} or {"table": [[nm, power], ...]}.
LightSpectrum parseLightSpectrum(const Value& v) {
  v.object("a light spectrum ({\"blackbody\": kelvin} or {\"table\": [[nm, power], ...]})", {"blackbody", "table"});
  LightSpectrum s;
  if (v["blackbody"].present() == v["table"].present())
    v.expected("one of \"blackbody\" or \"table\"", v["blackbody"].present() ? "both" : "neither");
  if (v["blackbody"].present()) {
    s.kind = LightSpectrum::Kind::Blackbody;
    s.kelvin = v["blackbody"].number("a temperature in [500, 100000] (kelvin)", [](double x) { return x >= 500.0 && x <= 1e5; });
    return s;
  }
  const Value table = v["table"];
  const std::size_t n = table.array("an array of at least 2 [nm, relative power] pairs", 2);
  s.kind = LightSpectrum::Kind::Table;
  for (std::size_t i = 0; i < n; ++i) {
    const Value e = table[i];
    if (!e.json().is_array() || e.json().size() != 2) e.expected("a [nm, relative power] pair");
    const double nm = e[0].number("a wavelength in [300, 1000] (nm)", [](double x) { return x >= 300.0 && x <= 1000.0; });
    const double p = e[1].number("a relative power in [0, 1e30]", [](double x) { return x >= 0.0 && x <= kMaxRadiometric; });
    if (!s.table.empty() && !(nm > s.table.back()[0]))
      e[0].expected("a wavelength greater than the previous entry's (" + describe(Json(s.table.back()[0])) + " nm)");
    s.table.push_back({nm, p});
  }
  if (!(maxComponent(spectrumColour(s)) > 0.0)) table.fail("the spectrum has no power between 380 and 780 nm");
  return s;
}

Light parseLight(const Value& v, std::size_t index) {
  if (!v.json().is_object()) v.object("a light", {});
  const std::string type = v["type"].present() ? v["type"].oneOf("a light type", {"point", "spot", "directional"}) : "point";
  // Only the keys of the light's type (an "irradiance" on a point light is an error).
  std::vector<std::string> keys = {"name", "type"};
  if (type == "point") keys.insert(keys.end(), {"position", "intensity"});
  if (type == "spot") keys.insert(keys.end(), {"position", "direction", "intensity", "inner_cone_angle", "outer_cone_angle"});
  if (type == "directional") keys.insert(keys.end(), {"direction", "irradiance"});
  keys.insert(keys.end(), {"colour", "color", "spectrum"});
  v.object("a " + type + " light", keys);
  Light light;
  light.type = type == "spot" ? LightType::Spot : type == "directional" ? LightType::Directional : LightType::Point;
  light.name = v["name"].present() ? v["name"].string("a string") : "light" + std::to_string(index);
  const char* amountKey = light.isDirectional() ? "irradiance" : "intensity";
  const std::string units = light.isDirectional() ? "W/m^2" : "W/sr";
  if (!light.isDirectional()) light.position = v["position"].point();
  if (light.type != LightType::Point) light.direction = normalized(v["direction"].direction());
  light.intensity = v[amountKey].number("a number >= 0 (" + units + ")", nonNegative);
  if (light.intensity > kMaxRadiometric) v[amountKey].expected(radiometricRange(units));
  if (light.type == LightType::Spot) {
    light.outerConeRadians = v["outer_cone_angle"].present() ? coneAngle(v["outer_cone_angle"]) : M_PI / 4.0;
    if (!(light.outerConeRadians > 0.0)) v["outer_cone_angle"].expected("an angle in degrees in (0, 90]");
    if (v["inner_cone_angle"].present()) {
      light.innerConeRadians = coneAngle(v["inner_cone_angle"]);
      if (!(light.innerConeRadians < light.outerConeRadians))
        v["inner_cone_angle"].expected("an angle smaller than outer_cone_angle (" +
                                       describe(Json(light.outerConeRadians * 180.0 / M_PI)) + " degrees)");
    }
  }
  const Value colour = v["colour"], color = v["color"];
  if (colour.present() && color.present()) color.fail("give \"colour\" or its synonym \"color\", not both");
  const Value& given = colour.present() ? colour : color;
  if (v["spectrum"].present()) {
    if (given.present()) given.fail("give a light's \"spectrum\" or its colour, not both (a spectrum sets the colour)");
    light.spectrum = parseLightSpectrum(v["spectrum"]);
    light.colour = spectrumColour(light.spectrum);
  }
  if (given.present()) {
    light.colour = given.colour(nonNegative, ">= 0");
    for (int c = 0; c < 3; ++c)
      if (light.colour[c] * light.intensity > kMaxRadiometric || light.colour[c] > kMaxRadiometric)
        given[std::size_t(c)].expected(radiometricRange(units + ", " + amountKey + " times colour"),
                                       describe(given.json()[c]) + " with " + amountKey + " " + describe(v[amountKey].json()));
  }
  return light;
}

// A dielectric's dispersion (scene/dispersion.h): {"abbe": V_d} with the material's "ior" as n_d,
// {"cauchy": {"A", "B"[, "C"]}} or {"sellmeier": {"B": [3], "C": [3]}} (micrometres), which set
// the ior themselves (n at the d line).
void parseDispersion(const Value& v, const Value& ior, Material& m) {
  const std::string what = "a dispersion ({\"abbe\": V_d}, {\"cauchy\": {\"A\", \"B\", \"C\"}} or {\"sellmeier\": {\"B\", \"C\"}})";
  v.object(what, {"abbe", "cauchy", "sellmeier"});
  const int given = int(v["abbe"].present()) + int(v["cauchy"].present()) + int(v["sellmeier"].present());
  if (given != 1) v.expected(what + ", exactly one model", std::to_string(given) + " models");
  Dispersion& d = m.dispersion;
  if (v["abbe"].present()) {
    d.model = Dispersion::Model::Abbe;
    d.abbe = v["abbe"].number("an Abbe number in [1, 1e4] (V_d; glass 20 to 90)", [](double x) { return x >= 1.0 && x <= 1e4; });
    if (!(m.ior > 1.0)) ior.expected("an ior > 1 for an Abbe number (n_d)", describe(Json(m.ior)));
    d.nd = m.ior;
  } else {
    if (ior.present()) ior.fail("a Cauchy or Sellmeier dispersion sets the index itself: leave out \"ior\"");
    if (v["cauchy"].present()) {
      const Value c = v["cauchy"];
      c.object("Cauchy coefficients (A, B in um^2, C in um^4)", {"A", "B", "C"});
      d.model = Dispersion::Model::Cauchy;
      d.cauchy[0] = c["A"].number("a number (Cauchy A)");
      d.cauchy[1] = c["B"].number("a number (Cauchy B, um^2)");
      if (c["C"].present()) d.cauchy[2] = c["C"].number("a number (Cauchy C, um^4)");
    } else {
      const Value c = v["sellmeier"];
      c.object("Sellmeier coefficients (B1..3, C1..3 in um^2)", {"B", "C"});
      d.model = Dispersion::Model::Sellmeier;
      const Vec3 b = c["B"].vec3("an array of 3 numbers (B1, B2, B3)", "a finite number");
      const Vec3 cc = c["C"].vec3("an array of 3 numbers (C1, C2, C3 in um^2)", "a number >= 0", nonNegative);
      for (int i = 0; i < 3; ++i) d.sellmeierB[size_t(i)] = b[i], d.sellmeierC[size_t(i)] = cc[i];
    }
    m.ior = d.ior(kFraunhoferD);
  }
  // A Sellmeier term B l^2 / (l^2 - C) has a pole at l = sqrt(C) um: refused where a bake may
  // sample it (bake.wavelengths: 360..830 nm), whatever B (a grid of wavelengths steps over it).
  if (d.model == Dispersion::Model::Sellmeier)
    for (int i = 0; i < 3; ++i) {
      const double poleNm = 1e3 * std::sqrt(d.sellmeierC[size_t(i)]);
      if (d.sellmeierB[size_t(i)] != 0.0 && poleNm >= 360.0 && poleNm <= 830.0) {
        std::ostringstream msg;
        msg.precision(9);
        msg << "the Sellmeier term " << i + 1 << " (B = " << d.sellmeierB[size_t(i)] << ") has a pole at sqrt(C) = " << poleNm
            << " nm, where the index is infinite; poles must lie outside the wavelengths a bake samples (360..830 nm)";
        v["sellmeier"]["C"][size_t(i)].fail(msg.str());
      }
    }
  // Every wavelength a bake may sample (bake.wavelengths: 360..830 nm) gets a finite index in
  // [1, 10]: checked every nanometre here (without poles inside, the index is smooth there), and at
  // the bake's own samples once its settings are known (bake/spectral_response.h,
  // checkDispersionAtSamples).
  for (int nm = 360; nm <= 830; ++nm) {
    const double n = d.ior(nm);
    if (!std::isfinite(n) || n < 1.0 || n > 10.0)
      v.fail("the dispersion gives an index of " + describe(Json(n)) + " at " + std::to_string(nm) +
             " nm; it must be finite and in [1, 10] over 360..830 nm");
  }
}

Material parseMaterial(const Value& v) {
  v.object("a material", {"name", "type", "albedo", "reflectance", "ior", "attenuation_colour", "attenuation_color",
                           "attenuation_distance", "dispersion"});  // typos first
  const std::string type = v["type"].oneOf("a material type", {"diffuse", "mirror", "dielectric", "interface"});
  const std::map<std::string, std::vector<std::string>> parameters = {
      {"diffuse", {"albedo"}}, {"mirror", {"reflectance"}}, {"interface", {}},
      {"dielectric", {"ior", "attenuation_colour", "attenuation_color", "attenuation_distance", "dispersion"}}};
  std::vector<std::string> keys = {"name", "type"};
  for (const std::string& k : parameters.at(type)) keys.push_back(k);
  v.object("a " + type + " material", keys);

  Material m;
  const std::string nameWhat = "a material name (a non-empty string)";
  m.name = v["name"].string(nameWhat);
  if (m.name.empty()) v["name"].expected(nameWhat);
  if (type == "diffuse") {
    m.kind = MaterialKind::Diffuse;
    if (v["albedo"].present()) m.albedo = v["albedo"].colour(unitInterval, "in [0, 1]");
  } else if (type == "mirror") {
    m.kind = MaterialKind::Mirror;
    if (v["reflectance"].present()) m.reflectance = v["reflectance"].colour(unitInterval, "in [0, 1]");
  } else if (type == "interface") {
    // An index-matched boundary (scene/medium.h): a dielectric of index 1, which light crosses
    // unbent and unreflected; its shape bounds a medium.
    m.kind = MaterialKind::Dielectric;
    m.ior = 1.0;
  } else {
    m.kind = MaterialKind::Dielectric;
    if (v["ior"].present()) m.ior = v["ior"].number("a number > 0 (index of refraction)", positive);
    // Absorbing glass (glTF KHR_materials_volume's attenuationColor and attenuationDistance).
    const Value colour = v["attenuation_colour"], color = v["attenuation_color"];
    if (colour.present() && color.present())
      color.fail("give \"attenuation_colour\" or its synonym \"attenuation_color\", not both");
    const Value& given = colour.present() ? colour : color;
    if (given.present()) m.attenuationColour = given.colour(openUnitInterval, "in (0, 1]");
    if (v["attenuation_distance"].present())
      m.attenuationDistance = v["attenuation_distance"].number("a distance > 0 (scene units)", positive);
    if (given.present() != v["attenuation_distance"].present())
      (given.present() ? v["attenuation_distance"] : given)
          .fail("absorbing glass needs both attenuation_colour and attenuation_distance");
    if (v["dispersion"].present()) parseDispersion(v["dispersion"], v["ior"], m);
  }
  return m;
}

Camera parseCamera(const Value& v) {
  v.object("the camera", {"eye", "look_at", "up", "fov_y_degrees", "width", "height"});
  Camera c;
  c.eye = v["eye"].point();
  c.lookAt = v["look_at"].point();
  const Vec3 view = c.lookAt - c.eye;
  if (!(view.length() > 0.0) || !std::isfinite(view.length())) {
    v["look_at"].expected("a point different from \"eye\" " + describe(c.eye));
  }
  if (v["up"].present()) c.up = v["up"].direction();
  c.up = normalized(c.up);
  if (!(normalized(view).cross(c.up).length() > kParallelSine)) {
    v["up"].expected("an up vector not parallel to the view direction (look_at - eye)",
                     describe(c.up) + (v["up"].present() ? "" : " (the default)"));
  }
  c.fovYDegrees = v["fov_y_degrees"].number("a number of degrees in (0, 180)",
                                            [](double x) { return x > 0.0 && x < 180.0; });
  c.width = v["width"].integer(1, kMaxImageSize);
  c.height = v["height"].integer(1, kMaxImageSize);
  return c;
}

// The bake settings of `v` over `base`: each key given replaces base's value. In a scene's own
// "bake" object (`overlay` false) voxel_size, light_image_resolution and max_specular_events are
// required; a settings file (`overlay` true) may give any keys, the rest stay base's. The checks
// that tie two keys together (light_image_resolution and light_image_max_level, min_nm and max_nm)
// are made on the merged values and name a key the file gives.
BakeSettings parseBake(const Value& v, const BakeSettings& base, bool overlay) {
  v.object("the bake settings", {"bounds", "voxel_size", "light_image_resolution", "light_image_max_level",
                                 "refine_angle_degrees", "refine_flux_ratio", "refine_flux_variation", "max_beam_width_voxels", "min_beam_width_voxels",
                                 "edge_refine_levels", "boundary_bisections", "refine_path_throughput", "flux_cutoff", "flux_model", "tolerance", "weak_branch_throughput", "weak_media_coarsening",
                                 "max_specular_events", "receiver_extension_voxels", "narrow_band_voxels",
                                 "memory_limit_gib", "wavelengths", "store_direct_light_in_media", "quality"});
  BakeSettings b = base;
  // A required key of the scene's bake object; in a settings file, only when given.
  auto given = [&](const char* key) { return !overlay || v[key].present(); };
  if (const Value bounds = v["bounds"]; bounds.present()) {
    const std::string what = "\"auto\" or an object {\"min\": [x, y, z], \"max\": [x, y, z]}";
    if (bounds.json().is_string()) {
      if (bounds.json() != "auto") bounds.expected(what);
      b.autoBounds = true;
    } else {
      if (!bounds.json().is_object()) bounds.expected(what);
      bounds.object("the bake bounds", {"min", "max"});
      b.bounds.min = bounds["min"].point();
      b.bounds.max = bounds["max"].point();
      if (b.bounds.empty()) {
        bounds["max"].expected("a point greater than \"min\" in every component",
                               describe(b.bounds.max) + " with min " + describe(b.bounds.min));
      }
      b.autoBounds = false;
    }
  }
  if (given("voxel_size")) {
    b.voxelSize = v["voxel_size"].number("a number > 0 (world units)", positive);
    if (b.voxelSize < kMinVoxelSize)
      v["voxel_size"].expected("a number >= 1.5e-05 (world units; OpenVDB's grid transform needs voxel_size^3 >= 3e-15)");
  }
  if (given("light_image_resolution"))
    b.lightImageResolution = v["light_image_resolution"].integer(1, kMaxLightImageResolution);
  if (v["light_image_max_level"].present()) {
    b.lightImageMaxLevel = v["light_image_max_level"].integer(0, 20);
    b.quality = LightImageQuality::Fixed;  // a level given is the level used (over a glTF's quality too)
  }
  if (const Value quality = v["quality"]; quality.present()) {
    const std::string what = "\"draft\", \"default\" or \"final\"";
    if (!quality.json().is_string()) quality.expected(what);
    const std::string name = quality.json().get<std::string>();
    if (name == "draft") b.quality = LightImageQuality::Draft;
    else if (name == "default") b.quality = LightImageQuality::Default;
    else if (name == "final") b.quality = LightImageQuality::Final;
    else quality.expected(what);
    if (v["light_image_max_level"].present())
      quality.expected("either \"quality\" (each light's maximum level from the voxel size) or \"light_image_max_level\", "
                       "not both", name);
  }
  if ((int64_t(b.lightImageResolution) << b.lightImageMaxLevel) > (int64_t(1) << 20)) {
    if (v["light_image_max_level"].present())
      v["light_image_max_level"].expected("a level with light_image_resolution * 2^level <= 2^20",
                                          std::to_string(b.lightImageMaxLevel));
    // Only in a settings file: the resolution it gives, with the level it leaves as it was.
    v["light_image_resolution"].expected("a resolution with light_image_resolution * 2^light_image_max_level <= 2^20 "
                                         "(light_image_max_level " + std::to_string(b.lightImageMaxLevel) +
                                             ", not given here)",
                                         std::to_string(b.lightImageResolution));
  }
  if (v["refine_angle_degrees"].present()) {
    b.refineAngleDegrees = v["refine_angle_degrees"].number("a number > 0 (degrees)", positive);
  }
  if (v["refine_flux_ratio"].present()) {
    b.refineFluxRatio = v["refine_flux_ratio"].number("a number > 0 (relative flux density difference)", positive);
  }
  if (v["refine_flux_variation"].present()) {
    b.refineFluxVariation = v["refine_flux_variation"].number("a number >= 0 (throughput times relative flux density variation; 0: off)", nonNegative);
  }
  if (v["max_beam_width_voxels"].present()) {
    b.maxBeamWidthVoxels = v["max_beam_width_voxels"].number("a number > 0 (voxels)", positive);
  }
  if (v["min_beam_width_voxels"].present()) {
    b.minBeamWidthVoxels = v["min_beam_width_voxels"].number("a number >= 0 (voxels)", nonNegative);
  }
  if (v["edge_refine_levels"].present()) b.edgeRefineLevels = v["edge_refine_levels"].integer(0, 12);
  if (v["boundary_bisections"].present()) b.boundaryBisections = v["boundary_bisections"].integer(0, 40);
  if (v["refine_path_throughput"].present()) {
    b.refinePathThroughput = v["refine_path_throughput"].number("a number in [0, 1] (throughput)",
                                                                [](double x) { return x >= 0.0 && x <= 1.0; });
  }
  if (v["flux_cutoff"].present()) {
    b.fluxCutoff = v["flux_cutoff"].number("a number in [0, 1) (fraction of the peak flux density)",
                                           [](double x) { return x >= 0.0 && x < 1.0; });
  }
  if (const Value model = v["flux_model"]; model.present()) {
    const std::string what = "\"triangle-area\", \"wavefront\" or \"auto\"";
    if (!model.json().is_string()) model.expected(what);
    const std::string name = model.json().get<std::string>();
    if (name == "triangle-area") b.fluxModel = FluxModel::TriangleArea;
    else if (name == "wavefront") b.fluxModel = FluxModel::Wavefront;
    else if (name == "auto") b.fluxModel = FluxModel::Auto;
    else model.expected(what);
  }
  if (v["tolerance"].present()) {
    b.tolerance = v["tolerance"].number("a number >= 0 (relative flux density disagreement; 0: off)", nonNegative);
  }
  if (v["weak_branch_throughput"].present()) {
    b.weakBranchThroughput = v["weak_branch_throughput"].number(
        "a number in [0, 1) (branch throughput below which a refined cell rasterizes it once; 0: off)",
        [](double x) { return x >= 0.0 && x < 1.0; });
  }
  if (v["weak_media_coarsening"].present()) b.weakMediaCoarsening = v["weak_media_coarsening"].integer(1, 8);
  if (given("max_specular_events")) b.maxSpecularEvents = v["max_specular_events"].integer(0, kMaxSpecularEvents);
  if (v["receiver_extension_voxels"].present()) {
    b.receiverExtension = v["receiver_extension_voxels"].number("a number >= 0 (voxels)", nonNegative);
    if (b.receiverExtension > kMaxVoxelsSetting) v["receiver_extension_voxels"].expected("a number in [0, 1e6] (voxels)");
  }
  if (v["narrow_band_voxels"].present()) {
    b.narrowBandVoxels = v["narrow_band_voxels"].number("a number >= 0 (voxels; 0 stores the full volume)", nonNegative);
    if (b.narrowBandVoxels > kMaxVoxelsSetting)
      v["narrow_band_voxels"].expected("a number in [0, 1e6] (voxels; 0 stores the full volume)");
  }
  if (v["memory_limit_gib"].present()) {
    b.memoryLimitGiB = v["memory_limit_gib"].number("a number > 0 (GiB)", positive);
  }
  // Issue 32: keep the light that has only crossed index-matched boundaries in the grids (any
  // version: a file that leaves it out bakes as the program's default, which never needed a key).
  if (const Value d = v["store_direct_light_in_media"]; d.present()) {
    if (!d.json().is_boolean()) d.expected("true or false");
    b.storeDirectLightInMedia = d.json().get<bool>();
  }
  if (const Value w = v["wavelengths"]; w.present()) {
    w.object("the wavelength samples of dispersion", {"samples", "min_nm", "max_nm", "spread"});
    if (w["spread"].present()) {
      if (!w["spread"].json().is_boolean()) w["spread"].expected("true or false");
      b.spreadWavelengths = w["spread"].json().get<bool>();
    }
    if (w["samples"].present()) b.wavelengthSamples = w["samples"].integer(2, kMaxWavelengthSamples);
    auto visible = [](double x) { return x >= 360.0 && x <= 830.0; };
    if (w["min_nm"].present()) b.wavelengthMinNm = w["min_nm"].number("a wavelength in [360, 830] (nm)", visible);
    if (w["max_nm"].present()) b.wavelengthMaxNm = w["max_nm"].number("a wavelength in [360, 830] (nm)", visible);
    if (!(b.wavelengthMaxNm > b.wavelengthMinNm) && overlay && !w["max_nm"].present())
      w["min_nm"].expected("a wavelength less than max_nm (" + describe(Json(b.wavelengthMaxNm)) + " nm, not given here)",
                           describe(Json(b.wavelengthMinNm)));
    if (!(b.wavelengthMaxNm > b.wavelengthMinNm))
      w["max_nm"].expected("a wavelength greater than min_nm (" + describe(Json(b.wavelengthMinNm)) + " nm)",
                           describe(Json(b.wavelengthMaxNm)));
  }
  return b;
}

RenderSettings parseRender(const Value& v) {
  v.object("the render settings", {"max_eye_depth", "samples_per_pixel", "exposure", "background"});
  RenderSettings r;
  if (v["max_eye_depth"].present()) r.maxEyeDepth = v["max_eye_depth"].integer(0, kMaxEyeDepth);
  if (v["samples_per_pixel"].present()) r.samplesPerPixel = v["samples_per_pixel"].integer(1, kMaxSamplesPerPixel);
  if (v["exposure"].present()) r.exposure = v["exposure"].number("a finite number (stops)");
  if (v["background"].present()) {
    r.background = v["background"].colour(nonNegative, ">= 0");
    for (int c = 0; c < 3; ++c)
      if (r.background[c] > kMaxRadiometric) v["background"][std::size_t(c)].expected(radiometricRange("W/(sr m^2)"));
  }
  return r;
}

// The grid's voxel indices (world coordinate / voxel size) must fit OpenVDB's index range: over the
// explicit bounds, or over the geometry (where automatic bounds come from). Checked at load so
// that a bake never fails there after its light image is traced.
void checkIndexRange(const Scene& scene, const Value& bake) {
  const BakeSettings& b = scene.bake;
  const Bounds region = b.autoBounds ? scene.geometryBounds() : b.bounds;
  if (!region.hasPoints() || voxelIndicesFit(region, b.voxelSize)) return;
  const double reach = voxelIndexReach(region);
  std::ostringstream got;
  got.precision(6);
  got << b.voxelSize << ", with the " << (b.autoBounds ? "geometry (automatic bounds)" : "bounds") << " reaching "
      << reach << " from the origin (" << reach / b.voxelSize << " voxels)";
  bake["voxel_size"].expected("a voxel size that keeps voxel indices within OpenVDB's range "
                              "(|coordinate| / voxel_size <= 2^30 along every axis)",
                              got.str());
}

Scene buildScene(const Json& doc, const JsonReader& reader, const fs::path& baseDir) {
  const Value root(reader, &doc, Pointer());
  if (!doc.is_object()) root.expected("a JSON object (the scene)");

  // The version first, so that a file written for another version fails with that message.
  const std::string version = std::to_string(kSceneFormatVersion);
  const std::string versionWhat = "format version 1 to " + version + " (\"version\": " + version + ")";
  const Value v = root["version"];
  if (!v.present() || !v.json().is_number()) v.expected(versionWhat);
  const double fileVersion = v.json().get<double>();
  if (fileVersion != 1 && fileVersion != 2 && fileVersion != kSceneFormatVersion) {
    v.expected(versionWhat, describe(v.json()) + " (this program reads versions 1 to " + version + ")");
  }
  root.object("the scene", {"version", "lights", "materials", "media", "medium", "shapes", "camera", "bake", "render"});
  // Media came with version 2: a version-1 file that uses them says so.
  for (const char* key : {"media", "medium"})
    if (fileVersion == 1 && root[key].present())
      root[key].fail("participating media need \"version\": 2 (this file says version 1)");
  // Dispersion and light spectra came with version 3.
  if (fileVersion < 3) {
    const std::string says = " (this file says version " + describe(v.json()) + ")";
    auto refuse = [&](const Value& at, const std::string& what) { at.fail(what + " need \"version\": 3" + says); };
    if (root["lights"].present() && root["lights"].json().is_array())
      for (std::size_t i = 0; i < root["lights"].json().size(); ++i)
        if (root["lights"][i].json().is_object() && root["lights"][i]["spectrum"].present())
          refuse(root["lights"][i]["spectrum"], "light spectra");
    if (root["materials"].present() && root["materials"].json().is_array())
      for (std::size_t i = 0; i < root["materials"].json().size(); ++i)
        if (root["materials"][i].json().is_object() && root["materials"][i]["dispersion"].present())
          refuse(root["materials"][i]["dispersion"], "dispersive materials");
    if (root["bake"].present() && root["bake"].json().is_object() && root["bake"]["wavelengths"].present())
      refuse(root["bake"]["wavelengths"], "wavelength samples");
  }

  Scene scene;
  const Value lights = root["lights"];
  const std::size_t lightCount = lights.array("a non-empty array of lights", 1);
  for (std::size_t i = 0; i < lightCount; ++i) scene.lights.push_back(parseLight(lights[i], i));

  std::map<std::string, int> materialIndex;
  if (const Value materials = root["materials"]; materials.present()) {
    const std::size_t count = materials.array("an array of materials");
    for (std::size_t i = 0; i < count; ++i) {
      Material m = parseMaterial(materials[i]);
      const auto [it, inserted] = materialIndex.emplace(m.name, int(i));
      if (!inserted) {
        materials[i]["name"].expected("a material name not used before",
                                      "\"" + m.name + "\" (already the name of /materials/" + std::to_string(it->second) + ")");
      }
      scene.materials.push_back(std::move(m));
    }
  }

  std::map<std::string, int> mediumIndex;
  if (const Value media = root["media"]; media.present()) {
    const std::size_t count = media.array("an array of media");
    for (std::size_t i = 0; i < count; ++i) {
      Medium m = parseMedium(media[i], baseDir);
      const auto [it, inserted] = mediumIndex.emplace(m.name, int(i));
      if (!inserted)
        media[i]["name"].expected("a medium name not used before",
                                  "\"" + m.name + "\" (already the name of /media/" + std::to_string(it->second) + ")");
      if (m.density) scene.inputFiles.push_back(m.density->source());
      scene.media.push_back(std::move(m));
    }
  }
  if (const Value medium = root["medium"]; medium.present()) scene.sceneMedium = lookupMedium(medium, mediumIndex);

  if (const Value shapes = root["shapes"]; shapes.present()) {
    const ShapeContext context{materialIndex, mediumIndex, scene.materials, baseDir, &scene.inputFiles};
    const std::size_t count = shapes.array("an array of shapes");
    for (std::size_t i = 0; i < count; ++i) scene.shapes.push_back(parseShape(shapes[i], i, context));
  }

  scene.camera = parseCamera(root["camera"]);
  scene.bake = parseBake(root["bake"], BakeSettings{}, false);
  checkIndexRange(scene, root["bake"]);
  if (root["render"].present()) scene.render = parseRender(root["render"]);
  return scene;
}

}  // namespace

Scene parseScene(const std::string& text, const std::string& sourceName) {
  const JsonReader reader(sourceName);
  const Json doc = parseJson(text, reader);
  const fs::path folder = fs::path(sourceName).parent_path();
  Scene scene = buildScene(doc, reader, folder.empty() ? fs::path(".") : folder);
  scene.sourcePath = sourceName;
  scene.inputFiles.insert(scene.inputFiles.begin(), sourceName);
  return scene;
}

BakeSettings parseBakeSettings(const std::string& text, const std::string& sourceName, const BakeSettings& base) {
  const JsonReader reader(sourceName);
  const Json doc = parseJson(text, reader);
  return parseBake(Value(reader, &doc, Pointer()), base, true);
}

BakeSettings loadBakeSettings(const std::string& path, const BakeSettings& base) {
  const std::string text =
      readInputFile(path, kMaxSceneFileBytes, "settings files", {{}, "cannot open settings file", "settings file refused"});
  return parseBakeSettings(text, path, base);
}

Scene loadScene(const std::string& path) {
  const std::string text = readInputFile(path, kMaxSceneFileBytes, "scene files", {{}, "cannot open scene file", "scene file refused"});
  return parseScene(text, path);
}

}  // namespace caustic
