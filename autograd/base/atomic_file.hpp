#pragma once
// Writing a file so that a crash never leaves a half-written one under the final name:
// write PATH.tmp-<pid>, fsync, rename over PATH, fsync the directory. Every output file of meshgrad
// (checkpoints, logs, PREP arrays and manifest, meshes, images, reports) is written through here.
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <string>
#include <unistd.h>

#include "autograd/base/error.hpp"

namespace mg {

namespace detail {

// Test-only disk fault (tests/cli/disk_fault_cli_test.cpp): MESHGRAD_FAIL_WRITE_AFTER=<bytes>[:<text>]
// lets the process write <bytes> bytes in total into files whose path contains <text> (any file
// when it is absent), then fails every further write into such a file with ENOSPC, as a full disk
// would. Read once; a malformed value is an error at the first write, never silently ignored.
struct WriteFault {
  bool on = false;
  std::string error;  // the malformed value's message
  uint64_t budget = 0;
  std::string match;
};

inline WriteFault& write_fault() {
  static WriteFault f = [] {
    WriteFault w;
    const char* v = std::getenv("MESHGRAD_FAIL_WRITE_AFTER");
    if (!v || !*v) return w;
    w.on = true;
    const std::string s = v;
    const size_t colon = s.find(':');
    const std::string bytes = s.substr(0, colon);
    char* end = nullptr;
    errno = 0;
    const unsigned long long n = std::strtoull(bytes.c_str(), &end, 10);
    if (bytes.empty() || *end || errno || bytes[0] == '-')
      w.error = msg("MESHGRAD_FAIL_WRITE_AFTER: expected <bytes>[:<path text>], got '", printable(s), "'");
    w.budget = n;
    if (colon != std::string::npos) w.match = s.substr(colon + 1);
    return w;
  }();
  return f;
}

}  // namespace detail

class AtomicFile {
 public:
  explicit AtomicFile(std::string path) : path_(std::move(path)) {
    tmp_ = path_ + ".tmp-" + std::to_string(::getpid());
    f_ = std::fopen(tmp_.c_str(), "wb");
    if (!f_) throw Error(msg(path_, ": cannot open for writing (", std::strerror(errno), ")"));
  }
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile() {  // not committed: leave the old file untouched
    if (f_) std::fclose(f_);
    if (!committed_) std::remove(tmp_.c_str());
  }

  void write(const void* data, size_t bytes) {
    detail::WriteFault& fault = detail::write_fault();
    if (fault.on && path_.find(fault.match) != std::string::npos) {
      if (!fault.error.empty()) throw Error(fault.error);
      const size_t allowed = bytes < fault.budget ? bytes : size_t(fault.budget);
      fault.budget -= allowed;
      if (allowed < bytes) {
        if (allowed) std::fwrite(data, 1, allowed, f_);  // a full disk takes what fits, then refuses
        throw Error(msg(path_, ": write failed (", std::strerror(ENOSPC), ")"));
      }
    }
    if (bytes && std::fwrite(data, 1, bytes, f_) != bytes)
      throw Error(msg(path_, ": write failed (", std::strerror(errno), ")"));
  }
  void write(const std::string& s) { write(s.data(), s.size()); }

  // Makes the new content visible under the final name, all of it or nothing.
  void commit() {
    if (std::fflush(f_) != 0 || ::fsync(fileno(f_)) != 0)
      throw Error(msg(path_, ": flush failed (", std::strerror(errno), ")"));
    const int closed = std::fclose(f_);
    f_ = nullptr;
    if (closed != 0) throw Error(msg(path_, ": close failed (", std::strerror(errno), ")"));
    if (std::rename(tmp_.c_str(), path_.c_str()) != 0)
      throw Error(msg(path_, ": rename from ", tmp_, " failed (", std::strerror(errno), ")"));
    committed_ = true;
    auto slash = path_.find_last_of('/');
    std::string dir = slash == std::string::npos ? "." : path_.substr(0, slash + 1);
    int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (fd >= 0) {
      ::fsync(fd);
      ::close(fd);
    }
  }

 private:
  std::string path_, tmp_;
  std::FILE* f_ = nullptr;
  bool committed_ = false;
};

// The whole file at once.
inline void write_file_atomic(const std::string& path, const std::string& content) {
  AtomicFile f(path);
  f.write(content);
  f.commit();
}

}  // namespace mg
