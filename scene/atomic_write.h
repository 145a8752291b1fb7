// Writing output files so that a run never loses a user's file and never reports success on a
// broken one (issue 12):
//
// * Every output path is checked before any work starts (checkOutputPaths): its folder exists and
//   is writable, the path is not a folder or other non-regular file, no two outputs (and no output
//   and input) name the same file.
// * The content goes to a temporary file beside the target (same folder, hidden name, same
//   extension, so format-by-extension writers such as OpenImageIO pick the same format). Every
//   write is checked through flush, fsync and close; only then is the file renamed into place.
//   A failure leaves the old file untouched and names the path and the system's reason.
// * Several outputs of one run are staged first and renamed together at the end (StagedOutput,
//   commitAll): every output is replaced or none, so a failing side output never costs the main
//   output; nothing the run did not create is ever removed.
// * A temporary file is registered for removal on SIGINT, SIGTERM and SIGHUP: the handler unlinks
//   it (async-signal-safe) and re-raises the signal with its default action, so the exit status is
//   the conventional one (130, 143, 129).
#pragma once
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

namespace caustic {

// One output of a program, for the checks before any work: `option` names it in messages
// ("-o", "--stats").
struct PlannedOutput {
  std::string option;
  std::string path;
};

// Checks every output: the path is not empty, its folder exists and is writable, the path is not
// a folder or another non-regular file (a device, a FIFO); throws OutputError naming the path.
// Two outputs naming the same file (after resolving "..", symbolic and hard links), or an output
// naming one of `inputs`, is an InputError.
void checkOutputPaths(const std::vector<PlannedOutput>& outputs, const std::vector<std::string>& inputs = {});

// The file a write to `path` replaces: `path` itself, or the target of a symbolic link (the link
// is kept and its target replaced).
std::string outputTarget(const std::string& path);

// A fresh temporary name beside the target of `path`: hidden, with the process id, a counter and
// the same extension ("dir/.name.tmp-123-0.png").
std::string temporaryPathFor(const std::string& path);

// An output written to a temporary file beside its target and renamed onto it by commit(). The
// destructor removes the temporary file unless it was committed; the target is never touched
// before commit().
class StagedOutput {
 public:
  // `what` names the content in messages ("caustics grids"). The temporary file is
  // `temporaryPath` when given (it must be in the target's folder), otherwise a fresh hidden name
  // there. It is registered for removal on SIGINT, SIGTERM and SIGHUP.
  StagedOutput(const std::string& path, std::string what, std::string temporaryPath = {});
  ~StagedOutput();
  StagedOutput(const StagedOutput&) = delete;
  StagedOutput& operator=(const StagedOutput&) = delete;

  const std::string& path() const { return path_; }
  const std::string& temporaryPath() const { return temp_; }

  // The content through a checked stream: all bytes written, flushed, fsync'ed and closed, or an
  // OutputError "PATH: cannot write WHAT: <reason>" with the system's reason (strerror).
  void writeStream(const std::function<void(std::ostream& out)>& write);
  // The content from a writer that takes a file name (OpenImageIO): it writes the temporary file,
  // which is then checked to exist and fsync'ed. Exceptions from `write` become OutputError.
  void writeFile(const std::function<void(const std::string& temporaryPath)>& write);
  // The temporary file was written by someone else (under temporaryPath()): it must exist and is
  // fsync'ed.
  void adoptWritten();
  // Renames the temporary file onto the target. Throws OutputError.
  void commit();
  // What commit() needs, checked before a run's first rename (commitAll): the folder exists and
  // is writable, the target is not a folder or another non-regular file, the temporary file is
  // there. Throws OutputError.
  void checkCommit() const;
  bool committed() const { return committed_; }

  // "PATH: cannot write WHAT: <message>"
  [[noreturn]] void fail(const std::string& message) const;

 private:
  void checkTarget() const;
  void syncTemporary();
  std::string path_, target_, what_, temp_;
  int slot_ = -1;
  bool committed_ = false;
};

// Commits every staged output, in order, all or none: every destination is checked first
// (checkCommit), each file a rename replaces is kept under a hidden name (".NAME.old-PID-N.EXT",
// a hard link) until every rename has succeeded, and on a failure the outputs renamed before it
// are put back as they were (their old file, or none) before the OutputError is thrown. SIGINT,
// SIGTERM and SIGHUP wait until it is done.
// `beforeRename`, where given, is called with the index of each output still to commit, just
// before its rename (after the checks): the tests' seam for a destination that changes between the
// checks and the renames, the one failure the checks cannot see in advance.
void commitAll(const std::vector<StagedOutput*>& outputs,
               const std::function<void(size_t index)>& beforeRename = {});

// A single output: writeFile() then commit().
void writeAtomically(const std::string& path, const std::string& what,
                     const std::function<void(const std::string& temporaryPath)>& write);
// A single output through a checked stream: writeStream() then commit().
void writeStreamAtomically(const std::string& path, const std::string& what,
                           const std::function<void(std::ostream& out)>& write);

// Registers a file to be unlinked if the process is killed by SIGINT, SIGTERM or SIGHUP (installs
// the handlers on first use, where the signal is not ignored). Returns a slot for
// forgetTemporaryFile(), or -1 when the registry is full or the path too long.
int rememberTemporaryFile(const std::string& path);
void forgetTemporaryFile(int slot);

}  // namespace caustic
