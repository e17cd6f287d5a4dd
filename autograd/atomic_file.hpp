#pragma once
// Writing a file so that a crash never leaves a half-written one under the final name:
// write PATH.tmp-<pid>, fsync, rename over PATH, fsync the directory.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <string>
#include <unistd.h>

#include "autograd/error.hpp"

namespace mg {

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
    if (bytes && std::fwrite(data, 1, bytes, f_) != bytes)
      throw Error(msg(path_, ": write failed (", std::strerror(errno), ")"));
  }
  void write(const std::string& s) { write(s.data(), s.size()); }

  // Makes the new content visible under the final name, all of it or nothing.
  void commit() {
    if (std::fflush(f_) != 0 || ::fsync(fileno(f_)) != 0)
      throw Error(msg(path_, ": flush failed (", std::strerror(errno), ")"));
    std::fclose(f_);
    f_ = nullptr;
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
