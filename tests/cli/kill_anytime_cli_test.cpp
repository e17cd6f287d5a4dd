// Kill at any moment: `meshgrad train` on the smoke config (all four stages, 3 epochs each) is
// killed with SIGKILL at 20 moments drawn from a fixed seed, five in each stage's time window of an
// uninterrupted run (the first window includes start-up and the run's assets), then resumed with
// --resume; every run must end with final.safetensors byte-identical to the uninterrupted one's, and
// after every kill each checkpoint on disk must read completely. The same for `meshgrad prepare`:
// after a kill PREP is either absent (and train refuses it) or complete and equal to an
// uninterrupted prepare's, and the next prepare succeeds.
#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "tests/cli/fault_fixture.hpp"

using namespace mg::test::fault;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Spawns the command, SIGKILLs it `at` seconds after the spawn; returns its exit code (-SIGKILL
// when the kill landed, 0 when it had already finished).
int kill_at(const std::vector<std::string>& args, double at) {
  const auto t0 = Clock::now();
  const pid_t pid = spawn_cli(args, root() + "/killed.log");
  std::this_thread::sleep_until(t0 + std::chrono::duration<double>(at));
  ::kill(pid, SIGKILL);  // a finished child is a zombie until waited for: the PID is still ours
  return wait_code(pid);
}

// Seeded moments in [a, b): 2^-32-resolution fractions of mt19937's fixed output sequence.
double moment(std::mt19937& gen, double a, double b) { return a + double(gen()) / 4294967296.0 * (b - a); }

}  // namespace

TEST_CASE("kill anytime: train killed at 20 seeded moments over all stages resumes to a bit-identical final model") {
  const std::string cfg = smoke_config(3), ref_run = root() + "/kill-reference";
  const std::vector<std::string> stages = {"id", "exp", "fusion", "e2e"};
  // The uninterrupted run, with the time each stage's folder and final.safetensors appear (polled
  // every millisecond); e2e's window ends at final, after which a kill finds the work done.
  std::vector<double> start(stages.size(), -1);
  double final_at = -1;
  const std::vector<std::string> args =
      train_args(tiny_prep(), cfg, ref_run, false);  // PREP made before the clock starts
  const auto t0 = Clock::now();
  const pid_t ref = spawn_cli(args, root() + "/kill-reference.log");
  while (::waitpid(ref, nullptr, WNOHANG) == 0) {
    for (size_t s = 0; s < stages.size(); ++s)
      if (start[s] < 0 && fs::exists(ref_run + "/" + stages[s])) start[s] = seconds_since(t0);
    if (final_at < 0 && fs::exists(ref_run + "/final.safetensors")) final_at = seconds_since(t0);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const double total = final_at > 0 ? final_at : seconds_since(t0);
  REQUIRE(fs::exists(ref_run + "/final.safetensors"));
  const std::string ref_final = file_bytes(ref_run + "/final.safetensors");
  for (size_t s = 1; s < stages.size(); ++s)
    if (start[s] < 0) start[s] = start[s - 1];  // a stage too short to be seen: an empty window
  MESSAGE("uninterrupted run: final after " << total << " s; stages start at " << start[0] << ", " << start[1] << ", "
                                            << start[2] << ", " << start[3] << " s");

  std::mt19937 gen(24);
  int killed = 0, finished_first = 0, temporaries = 0, identical = 0;
  std::map<std::string, int> landed;  // the last stage folder present at the kill
  const auto t_kills = Clock::now();
  for (int i = 0; i < 20; ++i) {
    const size_t s = size_t(i) % stages.size();
    const double at = moment(gen, s == 0 ? 0.0 : start[s], s + 1 < stages.size() ? start[s + 1] : total);
    CAPTURE(i);
    CAPTURE(at);
    const std::string run = root() + "/kill-" + std::to_string(i);
    const int code = kill_at(train_args(tiny_prep(), cfg, run, false), at);
    CHECK((code == -SIGKILL || code == 0));
    killed += code == -SIGKILL;
    finished_first += code == 0;
    std::string where = "start-up";
    for (auto& st : stages)
      if (fs::exists(run + "/" + st)) where = st;
    if (fs::exists(run + "/final.safetensors")) where = "final";
    ++landed[where];
    if (fs::exists(run)) {
      int tmp = 0;
      CHECK(not_whole(run, &tmp) == "");  // every checkpoint, log and asset reads completely
      temporaries += tmp;
    }
    Run resumed = cli(train_args(tiny_prep(), cfg, run, true));
    CHECK_MESSAGE(resumed.code == 0, resumed.err);
    CHECK(not_whole(run) == "");  // the resumed writer removed the killed one's temporaries
    const bool same = file_bytes(run + "/final.safetensors") == ref_final;
    CHECK(same);
    identical += same;
    fs::remove_all(run);
  }
  std::string where;
  for (auto& [k, n] : landed) where += " " + k + " " + std::to_string(n);
  MESSAGE("20 kill moments: " << killed << " killed (" << temporaries << " temporaries left mid-write), "
                              << finished_first << " finished first; at the kill:" << where << "; " << identical
                              << " resumed bit-identically; " << seconds_since(t_kills) << " s");
  CHECK(killed >= 12);  // the moments lie inside the run: most must land, whatever the machine's load
  CHECK(landed.size() >= 3);
}

TEST_CASE("kill anytime: prepare killed at 20 seeded moments leaves no half PREP that train accepts") {
  const std::string prep = root() + "/prep-kill", cfg = smoke_config(1);
  std::vector<std::string> args = prepare_args(prep);  // synthesises the data before the clock starts
  args.insert(args.end(), {"--augment", "300"});       // a longer prepare: more moments inside its writes
  const auto t0 = Clock::now();
  Run ref = cli(args);
  const double total = seconds_since(t0);
  REQUIRE_MESSAGE(ref.code == 0, ref.err);
  const auto complete = snapshot(prep);
  std::mt19937 gen(42);
  int killed = 0, absent = 0, whole = 0;
  for (int i = 0; i < 20; ++i) {
    fs::remove_all(prep);
    const double at = moment(gen, 0.0, total);
    CAPTURE(at);
    const int code = kill_at(args, at);
    killed += code == -SIGKILL;
    if (fs::exists(prep)) {
      CHECK(snapshot(prep) == complete);  // PREP appears complete or not at all
      ++whole;
    } else {
      Run t = cli(train_args(prep, cfg, root() + "/run-on-killed-prep", false));
      CHECK(t.code == 1);
      CHECK_MESSAGE(t.err.find(prep + "/manifest.json: cannot open") != std::string::npos, t.err);
      ++absent;
    }
  }
  // The next prepare succeeds, removes the killed runs' staging folders and writes the same PREP.
  fs::remove_all(prep);
  Run again = cli(args);
  CHECK_MESSAGE(again.code == 0, again.err);
  CHECK(snapshot(prep) == complete);
  for (auto& e : fs::directory_iterator(root()))
    CHECK_MESSAGE(e.path().filename().string().rfind("prep-kill.tmp-", 0) != 0, e.path());
  MESSAGE("prepare (" << total << " s): 20 kill moments, " << killed << " killed; PREP absent " << absent
                      << ", complete " << whole);
  CHECK(killed >= 10);
}
