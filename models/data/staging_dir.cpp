#include "models/data/staging_dir.hpp"

#include <cerrno>
#include <csignal>
#include <filesystem>
#include <unistd.h>
#include <vector>

#include "autograd/base/error.hpp"

namespace fs = std::filesystem;

namespace mg::data {

namespace {
void check_replaceable(const std::string& dir, const std::string& marker) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return;
  if (!fs::is_directory(dir, ec)) throw Error(msg(dir, ": exists and is not a folder; choose another output path"));
  if (fs::is_empty(dir, ec)) return;
  if (!fs::exists(fs::path(dir) / marker, ec))
    throw Error(msg(dir, ": exists and was not written by meshgrad (no ", marker,
                    "); remove it or choose another output path"));
}
// The pid of `name` if it is `prefix` followed by digits only, else 0.
pid_t pid_suffix(const std::string& name, const std::string& prefix) {
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) return 0;
  const std::string digits = name.substr(prefix.size());
  if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) return 0;
  return pid_t(std::stol(digits));
}
bool dead(pid_t pid) { return pid > 0 && pid != ::getpid() && ::kill(pid, 0) != 0 && errno == ESRCH; }

// Cleans up after earlier runs that were killed (a live process's folders are kept, and so are
// those whose PID now belongs to another process: kill(2) cannot tell those apart; it is only space):
// - FINAL.tmp-<pid>: a staging folder, possibly as large as the output; removed.
// - FINAL.old-<pid>: the previous output, moved aside by a commit that was killed before its
//   second rename. Without a FINAL it is complete and the newest whole output, so it goes back to
//   FINAL; with one (the kill came after the second rename) it is removed.
void recover_dead_runs(const std::string& final_dir) {
  const fs::path parent = fs::path(final_dir).parent_path().empty() ? fs::path(".") : fs::path(final_dir).parent_path();
  const std::string base = fs::path(final_dir).filename().string();
  std::error_code ec;
  std::vector<fs::path> entries;  // listed first: the loop below renames and removes entries
  for (auto it = fs::directory_iterator(parent, ec); !ec && it != fs::directory_iterator(); it.increment(ec))
    entries.push_back(it->path());
  for (const fs::path& p : entries) {
    const std::string name = p.filename().string();
    std::error_code fs_ec;
    if (dead(pid_suffix(name, base + ".tmp-"))) {
      fs::remove_all(p, fs_ec);
    } else if (dead(pid_suffix(name, base + ".old-"))) {
      if (!fs::exists(final_dir, fs_ec)) fs::rename(p, final_dir, fs_ec);
      else fs::remove_all(p, fs_ec);
    }
  }
}

}  // namespace

StagingDir::StagingDir(std::string final_dir, std::string marker)
    : final_(std::move(final_dir)), marker_(std::move(marker)) {
  while (final_.size() > 1 && final_.back() == '/') final_.pop_back();
  if (final_.empty()) throw Error("output folder: empty path");
  recover_dead_runs(final_);
  check_replaceable(final_, marker_);
  tmp_ = final_ + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(tmp_, ec);  // a leftover of an earlier run of this very pid
  fs::create_directories(tmp_, ec);
  if (ec) throw Error(msg(tmp_, ": cannot create folder (", ec.message(), ")"));
}

StagingDir::~StagingDir() {
  if (committed_) return;
  std::error_code ec;
  fs::remove_all(tmp_, ec);
}

void StagingDir::commit() {
  check_replaceable(final_, marker_);  // it may have appeared while we were working
  std::error_code ec;
  std::string old;
  if (fs::exists(final_, ec)) {
    old = final_ + ".old-" + std::to_string(::getpid());
    fs::remove_all(old, ec);
    fs::rename(final_, old, ec);
    if (ec) throw Error(msg(final_, ": cannot move the previous output aside (", ec.message(), ")"));
  }
  fs::rename(tmp_, final_, ec);
  if (ec) {
    if (!old.empty()) fs::rename(old, final_, ec);
    throw Error(msg(final_, ": cannot rename ", tmp_, " into place (", ec.message(), ")"));
  }
  committed_ = true;
  if (!old.empty()) fs::remove_all(old, ec);
}

}  // namespace mg::data
