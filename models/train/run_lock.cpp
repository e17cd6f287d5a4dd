#include "models/train/run_lock.hpp"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <string>
#include <sys/file.h>
#include <unistd.h>

#include "autograd/base/error.hpp"
#include "models/train/run_files.hpp"

namespace mg::model {

namespace {

// The PID the holder wrote into the lock file, or "" when it cannot be read (a holder that has
// not written it yet, or a lock file of another program).
std::string holder_pid(int fd) {
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  if (n <= 0) return "";
  std::string s(buf, size_t(n));
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  for (char c : s)
    if (c < '0' || c > '9') return "";
  return s;
}

// NAME.tmp-<pid>, mg::AtomicFile's temporary for NAME, where NAME is a file train writes (eval's
// files in RUN/eval are not train's to clean up: an eval may be writing them right now).
bool is_train_temporary(const std::string& name) {
  const size_t at = name.rfind(".tmp-");
  if (at == std::string::npos || at + 5 == name.size()) return false;
  for (size_t i = at + 5; i < name.size(); ++i)
    if (name[i] < '0' || name[i] > '9') return false;
  for (const char* f : run_files::kWritten)
    if (name.compare(0, at, f) == 0) return true;
  return false;
}

}  // namespace

RunLock::RunLock(const std::string& run) {
  std::error_code ec;
  std::filesystem::create_directories(run, ec);
  if (ec) throw Error(msg(run, ": cannot create the run folder (", ec.message(), ")"));
  const std::string path = run_files::in_run(run, run_files::kLock);
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  // On a read-only file system an existing lock file still locks (flock needs no write access);
  // the run's first write then fails by its own name.
  if (fd_ < 0 && errno == EROFS) fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw Error(msg(path, ": cannot open the run's lock file (", std::strerror(errno), ")"));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    const std::string pid = err == EWOULDBLOCK ? holder_pid(fd_) : "";
    ::close(fd_);
    fd_ = -1;
    if (err != EWOULDBLOCK) throw Error(msg(path, ": cannot lock (", std::strerror(err), ")"));
    throw Error(msg(run, ": another meshgrad train is writing this run folder (",
                    pid.empty() ? std::string("its PID is unknown") : "PID " + pid, ", holding ", path,
                    "); wait for it to finish or choose another --out"));
  }
  // The PID is only a hint for the message above; the lock is the flock, not the file's content.
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) == 0) (void)!::pwrite(fd_, pid.data(), pid.size(), 0);
  // Holding the lock, no other process writes here: a temporary file in RUN or a stage folder is
  // what a killed writer left mid-write. Without this they pile up, one per kill.
  for (auto it = std::filesystem::recursive_directory_iterator(run, ec);
       !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    if (it.depth() >= 1) it.disable_recursion_pending();  // RUN and RUN/<stage> only
    std::error_code rm;
    if (it->is_regular_file(rm) && is_train_temporary(it->path().filename().string()))
      std::filesystem::remove(it->path(), rm);
  }
}

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace mg::model
