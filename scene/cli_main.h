// The exit statuses every program of the project uses (README.md, "Exit status"), and the one
// place that maps the library's exception kinds (errors.h) and CLI11's parse errors onto them:
// each main() parses with parseCommandLine and runs its work inside runReportingErrors.
//
//   0    success (also --help)
//   1    bad input: an option, the scene, a mesh, a caustics file (or one baked for another scene),
//        output paths that clash or cannot be created
//   2    the run could not finish: settings whose memory estimate exceeds bake.memory_limit_gib,
//        the working set passing it while running, out of memory, an output that could not be
//        written (existing files are left as they were), any other failure
//   128+N  killed by signal N (temporary files removed)
// tools/bench adds 3 (a benchmark target missed) for itself.
#pragma once
#include "errors.h"

#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>
#include <new>

namespace caustic {

inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 1;
inline constexpr int kExitFailure = 2;

// Parses the command line. Returns -1 when the program should go on; otherwise the status to exit
// with: 0 after --help, kExitBadInput (with "PROGRAM: error: ..." on stderr) for a bad option, where
// CLI11's own exit would give 105, 106, ...
inline int parseCommandLine(CLI::App& app, int argc, char** argv, const char* program) {
  try {
    app.parse(argc, argv);
    return -1;
  } catch (const CLI::Success& e) {  // --help, --help-all
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << program << ": error: " << e.what() << "\nRun with --help for more information.\n";
    return kExitBadInput;
  }
}

// Runs body() (which returns the exit status) and maps what it throws onto the table above.
template <typename Body>
int runReportingErrors(const char* program, Body&& body) {
  try {
    return body();
  } catch (const InputError& e) {
    std::cerr << program << ": error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const ResourceError& e) {
    std::cerr << program << ": error: " << e.what() << "\n";
    return kExitFailure;
  } catch (const OutputError& e) {
    std::cerr << program << ": error: " << e.what() << "\n";
    return kExitFailure;
  } catch (const std::bad_alloc&) {
    std::cerr << program << ": error: out of memory (std::bad_alloc)\n";
    return kExitFailure;
  } catch (const std::exception& e) {
    std::cerr << program << ": error: " << e.what() << "\n";
    return kExitFailure;
  }
}

}  // namespace caustic
