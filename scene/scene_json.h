// Loading and validating a scene JSON file (docs/scene-format.md). Every error is an InputError
// whose message starts with the file name and the place: "file:line:col" for malformed JSON,
// "file: /json/pointer" for a bad value, and says what was expected.
#pragma once
#include "scene.h"

#include <string>

namespace caustic {

// Parses, validates and loads meshes (paths relative to the scene file). Throws InputError.
Scene loadScene(const std::string& path);
// Same, from text; `sourceName` names the text in messages and resolves relative mesh paths.
Scene parseScene(const std::string& text, const std::string& sourceName);

// A bake settings file over `base` (the scene's settings): one JSON object with any of the keys
// (and the same rules and messages) of a scene's "bake" object, none required; each key given
// replaces base's value (inside "wavelengths" too), every other stays base's. Checks that tie two
// keys together are made on the merged values. Errors name the file and the JSON pointer inside
// it. Throws InputError.
BakeSettings loadBakeSettings(const std::string& path, const BakeSettings& base);
BakeSettings parseBakeSettings(const std::string& text, const std::string& sourceName, const BakeSettings& base);

}  // namespace caustic
