// What both fuzzers (scene_parser_fuzzer.cpp, gltf_fuzzer.cpp) share: the test that every file an
// input names stays inside the fuzzer's sandbox folder, so that the fuzzer never opens /dev/zero,
// a FIFO or a huge file (false hangs). Each fuzzer says which key names a file ("file" for a
// scene's meshes, "uri" for glTF buffers and images) and which names its sandbox holds.
#pragma once
#include <nlohmann/json.hpp>

#include <string>

namespace caustic::fuzz {

// A plain file name: [A-Za-z0-9_][A-Za-z0-9_.-]*, at most 255 characters (no folder, no "..").
inline bool plainName(const std::string& name) {
  if (name.empty() || name.size() > 255) return false;
  for (size_t i = 0; i < name.size(); ++i) {
    const char c = name[i];
    const bool alnum = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    if (!(alnum || (i > 0 && (c == '.' || c == '-')))) return false;
  }
  return true;
}

// True unless some string value that follows `key` (at any depth, duplicates included) fails
// `sandboxed`. Text that is not JSON is fine: the parsers under test reject it before they could
// open a file (the same nlohmann parser decides).
template <class Sandboxed>
bool valuesOfKeyAreSandboxed(const std::string& text, const std::string& key, Sandboxed sandboxed) {
  bool ok = true;
  bool afterKey = false;
  try {
    (void)nlohmann::json::parse(
        text,
        [&](int, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
          if (event == nlohmann::json::parse_event_t::key) {
            afterKey = parsed.is_string() && parsed.get_ref<const std::string&>() == key;
          } else if (event == nlohmann::json::parse_event_t::value && afterKey) {
            if (parsed.is_string() && !sandboxed(parsed.get_ref<const std::string&>())) ok = false;
          }
          return true;
        },
        /*allow_exceptions=*/true);
  } catch (const nlohmann::json::exception&) {
    return true;
  }
  return ok;
}

}  // namespace caustic::fuzz
