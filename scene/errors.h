// Typed exceptions thrown by library code; only main() catches them and picks an exit code
// (OpenVDB Exceptions.h style).
#pragma once
#include <stdexcept>
#include <string>

namespace caustic {

// Bad user input: the message names the file and place (line:column or JSON path) and what was
// expected, e.g. "scene.json: /lights/0/intensity: expected a number >= 0, got -3".
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A request the machine cannot satisfy (e.g. a grid too large for the memory limit).
class ResourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An output file could not be written.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace caustic
