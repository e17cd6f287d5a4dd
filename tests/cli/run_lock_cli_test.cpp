// One writer per run folder: while one `meshgrad train --out RUN` runs, a second one on RUN (with or
// without --resume) refuses at once with exit 1, naming the folder and the holder's PID; once the
// first is killed with SIGKILL the lock is gone with it and a new train on RUN succeeds.
#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <string>
#include <thread>

#include "tests/cli/fault_fixture.hpp"

using namespace mg::test::fault;

TEST_CASE("run lock: a second train on a run folder refuses at once, and a SIGKILLed holder leaves no stale lock") {
  const std::string run = root() + "/run-lock", cfg_long = smoke_config(400), cfg_short = smoke_config(1);
  const pid_t first = spawn_cli(train_args(tiny_prep(), cfg_long, run, false), root() + "/lock-first.log");
  const std::string pid = std::to_string(first);
  // The holder writes its PID into RUN/.lock once it holds the lock.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (file_bytes(run + "/.lock") != pid + "\n" && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  REQUIRE_MESSAGE(file_bytes(run + "/.lock") == pid + "\n", file_bytes(root() + "/lock-first.log"));
  REQUIRE(::waitpid(first, nullptr, WNOHANG) == 0);  // still training

  for (bool resume : {false, true}) {
    const auto t0 = std::chrono::steady_clock::now();
    Run second = cli(train_args(tiny_prep(), cfg_short, run, resume));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    MESSAGE("second train" << std::string(resume ? " --resume" : "") << ": exit " << second.code << " after " << seconds
                           << " s");
    CHECK(second.code == 1);
    CHECK_MESSAGE(
        second.err.find(run + ": another meshgrad train is writing this run folder (PID " + pid) != std::string::npos,
        second.err);
    CHECK(seconds < 10);  // refused at once, not after waiting for the holder
  }
  REQUIRE(::waitpid(first, nullptr, WNOHANG) == 0);  // the refusals did not disturb the holder
  REQUIRE(::kill(first, SIGKILL) == 0);
  CHECK(wait_code(first) == -SIGKILL);

  // The killed holder's PID is still in the file, but the kernel released its flock.
  CHECK(file_bytes(run + "/.lock") == pid + "\n");
  Run after = cli(train_args(tiny_prep(), cfg_short, run, true));
  CHECK_MESSAGE(after.code == 0, after.err);
  CHECK(fs::exists(run + "/final.safetensors"));
  CHECK(not_whole(run) == "");
}
