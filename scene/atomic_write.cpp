#include "atomic_write.h"

#include "errors.h"

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <ostream>
#include <streambuf>
#include <system_error>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

namespace caustic {
namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Temporary files removed on SIGINT / SIGTERM / SIGHUP

namespace {

constexpr int kSlots = 128;
constexpr std::size_t kMaxPath = 4096;

// state: 0 free, 1 being filled, 2 armed (the handler unlinks `path`).
struct Slot {
  std::atomic<int> state{0};
  char path[kMaxPath];
};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free atomics");
Slot g_slots[kSlots];

// While commitAll renames the outputs of a run into place (and, on a failure, puts the old files
// back), a signal waits for it to finish: the outputs are then all new or all old.
std::atomic<int> g_deferSignals{0};
std::atomic<int> g_pendingSignal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free atomics");

extern "C" void removeTemporariesAndReraise(int sig);

void installHandler(int sig) {
  struct sigaction action {};
  action.sa_handler = removeTemporariesAndReraise;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESETHAND | SA_RESTART;
  ::sigaction(sig, &action, nullptr);  // async-signal-safe
}

extern "C" void removeTemporariesAndReraise(int sig) {
  const int savedErrno = errno;
  if (g_deferSignals.load(std::memory_order_acquire) > 0) {
    // SA_RESETHAND restored the default action: put the handler back for commitAll's raise().
    g_pendingSignal.store(sig, std::memory_order_release);
    installHandler(sig);
    errno = savedErrno;
    return;
  }
  for (Slot& slot : g_slots)
    if (slot.state.load(std::memory_order_acquire) == 2) ::unlink(slot.path);  // async-signal-safe
  errno = savedErrno;
  // SA_RESETHAND restored the default action on entry; the signal is blocked until the handler
  // returns, and is then delivered again with the default action: the process ends with the
  // conventional status (128 + signal).
  ::raise(sig);
}

void installHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
      struct sigaction old {};
      if (::sigaction(sig, nullptr, &old) != 0) continue;
      if ((old.sa_flags & SA_SIGINFO) || old.sa_handler != SIG_DFL) continue;  // ignored, or someone else's
      installHandler(sig);
    }
    // Past a file-size limit (ulimit -f) a write fails with EFBIG, reported like a full disk,
    // instead of killing the process with SIGXFSZ and leaving the temporary file behind.
    struct sigaction old {};
    if (::sigaction(SIGXFSZ, nullptr, &old) == 0 && !(old.sa_flags & SA_SIGINFO) && old.sa_handler == SIG_DFL) {
      struct sigaction ignore {};
      ignore.sa_handler = SIG_IGN;
      sigemptyset(&ignore.sa_mask);
      ::sigaction(SIGXFSZ, &ignore, nullptr);
    }
  });
}

}  // namespace

int rememberTemporaryFile(const std::string& path) {
  installHandlers();
  if (path.empty() || path.size() >= kMaxPath || path.find('\0') != std::string::npos) return -1;
  for (int i = 0; i < kSlots; ++i) {
    int expected = 0;
    if (!g_slots[i].state.compare_exchange_strong(expected, 1, std::memory_order_acquire)) continue;
    std::memcpy(g_slots[i].path, path.c_str(), path.size() + 1);
    g_slots[i].state.store(2, std::memory_order_release);
    return i;
  }
  return -1;
}

void forgetTemporaryFile(int slot) {
  if (slot >= 0 && slot < kSlots) g_slots[slot].state.store(0, std::memory_order_release);
}

// ---------------------------------------------------------------------------------------------
// A stream buffer over a file descriptor that keeps the first write error (errno)

namespace {

class FdOutBuf : public std::streambuf {
 public:
  explicit FdOutBuf(int fd) : fd_(fd) { setp(buffer_, buffer_ + sizeof buffer_); }
  int error() const { return error_; }
  bool flushBuffer() {
    if (error_) return false;
    const char* p = pbase();
    std::size_t n = std::size_t(pptr() - pbase());
    while (n > 0) {
      const ssize_t written = ::write(fd_, p, n);
      if (written < 0) {
        if (errno == EINTR) continue;
        error_ = errno;
        return false;
      }
      if (written == 0) {
        error_ = EIO;
        return false;
      }
      p += written;
      n -= std::size_t(written);
    }
    setp(buffer_, buffer_ + sizeof buffer_);
    return true;
  }

 protected:
  int_type overflow(int_type ch) override {
    if (!flushBuffer()) return traits_type::eof();
    if (!traits_type::eq_int_type(ch, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(ch);
      pbump(1);
    }
    return traits_type::not_eof(ch);
  }
  int sync() override { return flushBuffer() ? 0 : -1; }
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override {
    if (!flushBuffer()) return pos_type(off_type(-1));
    const int whence = dir == std::ios_base::beg ? SEEK_SET : dir == std::ios_base::cur ? SEEK_CUR : SEEK_END;
    const off_t at = ::lseek(fd_, off_t(off), whence);
    if (at < 0) {
      error_ = errno;
      return pos_type(off_type(-1));
    }
    return pos_type(off_type(at));
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode which) override {
    return seekoff(off_type(pos), std::ios_base::beg, which);
  }

 private:
  int fd_;
  int error_ = 0;
  char buffer_[1 << 16];
};

std::string reason(int error) { return std::strerror(error ? error : EIO); }

std::string folderOf(const fs::path& path) {
  return path.parent_path().empty() ? std::string(".") : path.parent_path().string();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Checks before any work

std::string outputTarget(const std::string& path) {
  std::error_code ec;
  if (!fs::is_symlink(path, ec)) return path;
  // Follow the links by hand: weakly_canonical stops at a dangling link (whose target does not
  // exist yet), and the rename would then replace the link itself with a file.
  fs::path p = path;
  for (int hops = 0; hops < 40 && fs::is_symlink(p, ec); ++hops) {
    const fs::path link = fs::read_symlink(p, ec);
    if (ec) return path;
    p = link.is_absolute() ? link : p.parent_path() / link;
  }
  const fs::path target = fs::weakly_canonical(p, ec);
  return ec ? p.lexically_normal().string() : target.string();
}

void checkOutputPaths(const std::vector<PlannedOutput>& outputs, const std::vector<std::string>& inputs) {
  struct Resolved {
    const PlannedOutput* output;
    std::string canonical;
    bool exists = false;
    dev_t device = 0;
    ino_t inode = 0;
  };
  auto identify = [](const std::string& path, Resolved& r) {
    std::error_code ec;
    const fs::path canonical = fs::weakly_canonical(fs::absolute(path, ec), ec);
    r.canonical = ec ? fs::absolute(path).lexically_normal().string() : canonical.string();
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0) {
      r.exists = true;
      r.device = st.st_dev;
      r.inode = st.st_ino;
    }
  };
  auto same = [](const Resolved& a, const Resolved& b) {
    return a.canonical == b.canonical || (a.exists && b.exists && a.device == b.device && a.inode == b.inode);
  };

  std::vector<Resolved> resolved;
  for (const PlannedOutput& o : outputs) {
    if (o.path.empty()) throw OutputError(o.option + ": the output path is empty");
    const std::string target = outputTarget(o.path);
    const std::string folder = folderOf(fs::path(target));
    const std::string prefix = o.path + ": cannot write: ";
    struct stat st {};
    if (::stat(folder.c_str(), &st) != 0) {
      if (errno == ENOENT) throw OutputError(prefix + "folder '" + folder + "' does not exist");
      throw OutputError(prefix + "folder '" + folder + "': " + std::strerror(errno));
    }
    if (!S_ISDIR(st.st_mode)) throw OutputError(prefix + "'" + folder + "' is not a folder");
    if (::access(folder.c_str(), W_OK | X_OK) != 0)
      throw OutputError(prefix + "folder '" + folder + "' is not writable: " + std::strerror(errno));
    if (::stat(target.c_str(), &st) == 0) {
      if (S_ISDIR(st.st_mode)) throw OutputError(prefix + "a folder of that name exists");
      if (!S_ISREG(st.st_mode))
        throw OutputError(prefix + "it exists and is not a regular file (outputs are written to a temporary file "
                                   "and renamed into place)");
    }
    Resolved r;
    r.output = &o;
    identify(target, r);
    for (const Resolved& earlier : resolved)
      if (same(earlier, r))
        throw InputError(o.path + ": " + earlier.output->option + " and " + o.option +
                         " name the same file; give each output its own path");
    resolved.push_back(r);
  }
  for (const std::string& input : inputs) {
    if (input.empty()) continue;
    Resolved in;
    identify(input, in);
    if (!in.exists) continue;
    for (const Resolved& r : resolved)
      if (same(r, in))
        throw InputError(r.output->path + ": " + r.output->option + " would overwrite the input file '" + input + "'");
  }
}

// ---------------------------------------------------------------------------------------------
// Staged outputs

std::string temporaryPathFor(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  const fs::path target(outputTarget(path));
  return (fs::path(folderOf(target)) / ("." + target.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                                        std::to_string(counter++) + target.extension().string()))
      .string();
}

StagedOutput::StagedOutput(const std::string& path, std::string what, std::string temporaryPath)
    : path_(path), target_(outputTarget(path)), what_(std::move(what)), temp_(std::move(temporaryPath)) {
  if (temp_.empty()) temp_ = temporaryPathFor(path);
  slot_ = rememberTemporaryFile(temp_);
}

StagedOutput::~StagedOutput() {
  if (!committed_) ::unlink(temp_.c_str());
  forgetTemporaryFile(slot_);
}

void StagedOutput::fail(const std::string& message) const {
  // A writer that does not check its last buffered writes fails later, at the read-back, with a
  // message about the content: say when the file system is (nearly) full.
  std::string note;
  struct statvfs fsInfo {};
  if (message.find(std::strerror(ENOSPC)) == std::string::npos &&
      ::statvfs(folderOf(fs::path(target_)).c_str(), &fsInfo) == 0) {
    const unsigned long long freeBytes = (unsigned long long)fsInfo.f_bavail * fsInfo.f_frsize;
    if (freeBytes < (1u << 20))
      note = " (only " + std::to_string(freeBytes) + " bytes are free on that file system: it may be full)";
  }
  throw OutputError(path_ + ": cannot write " + what_ + ": " + message + note);
}

void StagedOutput::checkCommit() const {
  checkTarget();
  const std::string folder = folderOf(fs::path(target_));
  if (::access(folder.c_str(), W_OK | X_OK) != 0) fail("folder '" + folder + "' is not writable: " + std::strerror(errno));
  struct stat st {};
  if (::lstat(target_.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    fail("it is no longer a regular file (outputs are renamed into place)");
  if (::lstat(temp_.c_str(), &st) != 0 || !S_ISREG(st.st_mode))
    fail("temporary file '" + temp_ + "' is missing or not a regular file");
}

void StagedOutput::checkTarget() const {
  const std::string folder = folderOf(fs::path(target_));
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) fail("folder '" + folder + "' does not exist");
  if (fs::is_directory(target_, ec)) fail("a folder of that name exists");
}

void StagedOutput::writeStream(const std::function<void(std::ostream& out)>& write) {
  checkTarget();
  const int fd = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) fail("cannot create temporary file '" + temp_ + "': " + std::strerror(errno));
  std::string problem;
  {
    FdOutBuf buffer(fd);
    std::ostream out(&buffer);
    out.exceptions(std::ios::badbit | std::ios::failbit);  // stop at the first failed write
    try {
      write(out);
      out.flush();
    } catch (const std::exception& e) {
      problem = buffer.error() ? reason(buffer.error()) : e.what();
    }
    if (problem.empty() && (buffer.error() || !buffer.flushBuffer())) problem = reason(buffer.error());
  }
  if (problem.empty() && ::fsync(fd) != 0) problem = reason(errno);
  if (::close(fd) != 0 && problem.empty()) problem = reason(errno);
  if (!problem.empty()) fail(problem);
}

void StagedOutput::syncTemporary() {
  const int fd = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail("temporary file '" + temp_ + "' was not written: " + std::strerror(errno));
  std::string problem;
  struct stat st {};
  if (::fstat(fd, &st) != 0) problem = reason(errno);
  else if (!S_ISREG(st.st_mode)) problem = "temporary file '" + temp_ + "' is not a regular file";
  if (problem.empty() && ::fsync(fd) != 0) problem = reason(errno);
  if (::close(fd) != 0 && problem.empty()) problem = reason(errno);
  if (!problem.empty()) fail(problem);
}

void StagedOutput::writeFile(const std::function<void(const std::string& temporaryPath)>& write) {
  checkTarget();
  try {
    write(temp_);
  } catch (const std::exception& e) {
    fail(e.what());
  }
  syncTemporary();
}

void StagedOutput::adoptWritten() { syncTemporary(); }

void StagedOutput::commit() {
  if (committed_) return;
  if (::rename(temp_.c_str(), target_.c_str()) != 0)
    fail("cannot rename temporary file '" + temp_ + "': " + std::strerror(errno));
  committed_ = true;
  forgetTemporaryFile(slot_);
  slot_ = -1;
  // Make the rename itself durable (best effort: not every file system syncs folders).
  const int dir = ::open(folderOf(fs::path(target_)).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

namespace {

// "dir/.name.old-PID-N.ext": where the file a rename replaces is kept until every rename is done.
std::string backupPathFor(const std::string& target) {
  static std::atomic<unsigned> counter{0};
  const fs::path t(target);
  return (fs::path(folderOf(t)) / ("." + t.stem().string() + ".old-" + std::to_string(::getpid()) + "-" +
                                   std::to_string(counter++) + t.extension().string()))
      .string();
}

}  // namespace

void commitAll(const std::vector<StagedOutput*>& outputs, const std::function<void(size_t index)>& beforeRename) {
  std::vector<StagedOutput*> pending;
  for (StagedOutput* o : outputs)
    if (o && !o->committed()) pending.push_back(o);
  // Every destination is checked before the first rename.
  for (const StagedOutput* o : pending) o->checkCommit();

  struct Replaced {
    StagedOutput* output;
    std::string backup;  // the old file, kept under a hidden name; empty: there was none
  };
  std::vector<Replaced> done;
  // Keeps the file at `target` under a hidden name: a hard link (the target itself is untouched),
  // or where the file system has none, the file renamed aside. Empty when there is no old file.
  auto keepOld = [](const std::string& target, bool& movedAside) -> std::string {
    movedAside = false;
    struct stat st {};
    if (::lstat(target.c_str(), &st) != 0) return {};
    if (!S_ISREG(st.st_mode)) {  // only a file is kept aside (checkCommit refuses anything else)
      errno = EISDIR;
      return "";
    }
    const std::string backup = backupPathFor(target);
    if (::link(target.c_str(), backup.c_str()) == 0) return backup;
    if (::rename(target.c_str(), backup.c_str()) == 0) {
      movedAside = true;
      return backup;
    }
    return "";  // cannot keep it: the commit of this output is refused below
  };

  g_deferSignals.fetch_add(1, std::memory_order_acq_rel);
  auto finish = [] {
    g_deferSignals.fetch_sub(1, std::memory_order_acq_rel);
    if (const int sig = g_pendingSignal.exchange(0)) ::raise(sig);  // now: removes the temporaries, ends the process
  };
  std::string failure;
  for (size_t index = 0; index < pending.size(); ++index) {
    StagedOutput* o = pending[index];
    if (beforeRename) beforeRename(index);
    // Checked again just before the rename: a destination that became a folder (or anything but
    // a file) since the checks above fails here, and is never moved aside in place of a file.
    try {
      o->checkCommit();
    } catch (const OutputError& e) {
      failure = e.what();
      break;
    }
    const std::string target = outputTarget(o->path());
    bool movedAside = false;
    struct stat st {};
    const bool hadOld = ::lstat(target.c_str(), &st) == 0;
    const std::string backup = keepOld(target, movedAside);
    if (hadOld && backup.empty()) {
      failure = o->path() + ": cannot keep the old file while the outputs are replaced: " + std::strerror(errno);
      break;
    }
    try {
      o->commit();
      done.push_back({o, backup});
    } catch (const OutputError& e) {
      failure = e.what();
      if (movedAside) ::rename(backup.c_str(), target.c_str());
      else if (!backup.empty()) ::unlink(backup.c_str());
      break;
    }
  }
  if (failure.empty()) {
    for (const Replaced& r : done)
      if (!r.backup.empty()) ::unlink(r.backup.c_str());
    finish();
    return;
  }
  // Put back what the renames before the failure replaced, newest first.
  std::string notRestored;
  for (auto it = done.rbegin(); it != done.rend(); ++it) {
    const std::string target = outputTarget(it->output->path());
    const bool ok = it->backup.empty() ? ::unlink(target.c_str()) == 0 : ::rename(it->backup.c_str(), target.c_str()) == 0;
    if (!ok)
      notRestored += "; " + it->output->path() + " could not be restored" +
                     (it->backup.empty() ? std::string() : " (the old file is " + it->backup + ")") + ": " +
                     std::strerror(errno);
  }
  finish();
  throw OutputError(failure + (done.empty() ? std::string()
                                            : notRestored.empty() ? "; the outputs replaced before it were put back as they were"
                                                                  : notRestored));
}

void writeAtomically(const std::string& path, const std::string& what,
                     const std::function<void(const std::string& temporaryPath)>& write) {
  StagedOutput out(path, what);
  out.writeFile(write);
  out.commit();
}

void writeStreamAtomically(const std::string& path, const std::string& what,
                           const std::function<void(std::ostream& out)>& write) {
  StagedOutput out(path, what);
  out.writeStream(write);
  out.commit();
}

}  // namespace caustic
