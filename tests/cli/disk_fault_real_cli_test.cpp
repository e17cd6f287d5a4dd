// Disk faults for real, no hook: a full file system and a read-only one (a small tmpfs mounted by
// the test: it runs as root in CI; without the right to mount, those cases say so and only the
// hook-based tests of disk_fault_cli_test.cpp run), and the run folder removed while train writes
// it. Each ends train with exit 1 and a message naming the file and the system error; the outputs
// left are whole, and once the file system is writable again --resume gives the uninterrupted result.
#include <doctest/doctest.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <map>
#include <string>
#include <sys/mount.h>
#include <thread>

#include "tests/cli/fault_fixture.hpp"

using namespace mg::test::fault;

namespace {

// A tmpfs at `dir` for the test's lifetime; mounted() is false where the process may not mount.
class Tmpfs {
 public:
  Tmpfs(std::string dir, const std::string& size) : dir_(std::move(dir)) {
    fs::create_directories(dir_);
    mounted_ = ::mount("tmpfs", dir_.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
    if (!mounted_) why_ = std::strerror(errno);
  }
  ~Tmpfs() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }
  const std::string& why() const { return why_; }
  // Changes size or read-only-ness of the mounted file system, keeping its files.
  void remount(const std::string& options, unsigned long flags = 0) {
    REQUIRE(::mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT | flags, options.c_str()) == 0);
  }

 private:
  std::string dir_, why_;
  bool mounted_ = false;
};

}  // namespace

TEST_CASE(
    "disk faults for real: a full tmpfs stops train with ENOSPC, and --resume after it grows completes bit-identically") {
  const std::string ref = reference_final();
  // The run needs about 15 MB (four stages of last + best, 2.7 and 0.9 MB); 4 MB fills in stage exp.
  Tmpfs disk(root() + "/full", "4m");
  if (!disk.mounted()) {
    MESSAGE("no tmpfs (" << disk.why() << "): the full-disk case runs through the hook only");
    return;
  }
  const std::string run = root() + "/full/run";
  Run r = cli(train_args(tiny_prep(), smoke_config(2), run, false));
  CHECK(r.code == 1);
  CHECK_MESSAGE(r.err.find("(No space left on device)") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find(run + "/") != std::string::npos, r.err);
  MESSAGE("full tmpfs: " << r.err);
  CHECK(not_whole(run) == "");
  disk.remount("size=64m");
  Run resumed = cli(train_args(tiny_prep(), smoke_config(2), run, true));
  CHECK_MESSAGE(resumed.code == 0, resumed.err);
  CHECK(file_bytes(run + "/final.safetensors") == ref);
}

TEST_CASE("disk faults for real: a read-only file system stops train --resume with EROFS and changes nothing") {
  const std::string ref = resumed_reference_final();
  Tmpfs disk(root() + "/readonly", "64m");
  if (!disk.mounted()) {
    MESSAGE("no tmpfs (" << disk.why() << "): the read-only case runs through the hook only");
    return;
  }
  const std::string run = root() + "/readonly/run";
  Run one = cli(train_args(tiny_prep(), smoke_config(1), run, false));
  REQUIRE_MESSAGE(one.code == 0, one.err);
  const auto before = snapshot(run);
  disk.remount("size=64m", MS_RDONLY);
  Run r = cli(train_args(tiny_prep(), smoke_config(2), run, true));
  CHECK(r.code == 1);
  // The lock still works read-only; the first write of the run, its config, fails by name.
  CHECK_MESSAGE(r.err.find(run + "/config.json: cannot open for writing (Read-only file system)") != std::string::npos,
                r.err);
  MESSAGE("read-only tmpfs: " << r.err);
  CHECK(snapshot(run) == before);
  disk.remount("size=64m");
  Run resumed = cli(train_args(tiny_prep(), smoke_config(2), run, true));
  CHECK_MESSAGE(resumed.code == 0, resumed.err);
  CHECK(file_bytes(run + "/final.safetensors") == ref);
}

TEST_CASE("disk faults for real: the run folder removed while train writes it ends train with exit 1 naming the file") {
  const std::string run = root() + "/run-removed";
  const pid_t pid = spawn_cli(train_args(tiny_prep(), smoke_config(400), run, false), root() + "/removed.log");
  REQUIRE(wait_for_file(run + "/id/last.safetensors", 60));
  // Files may appear while the tree is being removed; repeat until it is gone.
  for (int i = 0; i < 100 && fs::exists(run); ++i) {
    std::error_code ec;
    fs::remove_all(run, ec);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const int code = wait_code(pid);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string err = file_bytes(root() + "/removed.log");
  MESSAGE("folder removed: exit " << code << " after " << seconds << " s: " << err);
  CHECK(code == 1);
  CHECK_MESSAGE(err.find(run + "/") != std::string::npos, err);
  CHECK_MESSAGE(err.find("(No such file or directory)") != std::string::npos, err);
}
