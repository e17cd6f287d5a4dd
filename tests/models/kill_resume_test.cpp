// Kill and resume: `meshgrad train` runs as a separate process and is killed with SIGKILL at several
// moments — the instant a checkpoint's temporary file appears (mid-write), shortly after, and at
// seeded random times — then resumed with --resume, until the run completes. After every kill each
// checkpoint on disk must load completely, and the finished run's checkpoints must be bit-identical
// to those of an uninterrupted run.
#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <map>
#include <poll.h>
#include <random>
#include <spawn.h>
#include <sys/inotify.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include "layers/safetensors.hpp"
#include "tests/models/train_fixture.hpp"

extern char** environ;
namespace fs = std::filesystem;

namespace {

pid_t spawn_train(const std::string& cfg, const std::string& run, bool resume) {
  std::vector<std::string> args = {MESHGRAD_CLI, "train", "--prep",  mg::test::tiny_prep(), "--config", cfg,
                                   "--out",      run,     "--quiet", "--threads",           "2"};
  if (resume) args.push_back("--resume");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, (run + ".log").c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  REQUIRE(rc == 0);
  return pid;
}

int wait_for(pid_t pid) {
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  return status;
}

// What ends a round: SIGKILL when the n-th checkpoint temporary file is created (plus a delay), or
// after a fixed time; n = 0 and no time: let the process finish.
struct Kill {
  int nth_tmp = 0;
  int delay_us = 0;
  double at_seconds = 0;
};

// Runs one round; returns true when the process was killed (false: it exited by itself).
bool run_round(const std::string& cfg, const std::string& run, bool resume, const Kill& k) {
  fs::create_directories(run);
  int in = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  REQUIRE(in >= 0);
  REQUIRE(inotify_add_watch(in, run.c_str(), IN_CREATE) >= 0);
  std::map<int, std::string> dirs;
  for (auto& e : fs::directory_iterator(run))
    if (e.is_directory()) dirs[inotify_add_watch(in, e.path().c_str(), IN_CREATE)] = e.path().string();
  const pid_t pid = spawn_train(cfg, run, resume);
  const auto t0 = std::chrono::steady_clock::now();
  int seen = 0;
  bool killed = false;
  while (!killed) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      ::close(in);
      REQUIRE_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0), "train failed; see " << run << ".log");
      return false;
    }
    pollfd p{in, POLLIN, 0};
    ::poll(&p, 1, 1);
    alignas(inotify_event) char buf[4096];
    ssize_t n;
    while (!killed && (n = ::read(in, buf, sizeof buf)) > 0) {
      for (char* q = buf; q < buf + n && !killed;) {
        auto* ev = reinterpret_cast<inotify_event*>(q);
        q += sizeof(inotify_event) + ev->len;
        const std::string name = ev->len ? ev->name : "";
        if (ev->mask & IN_ISDIR) {
          dirs[inotify_add_watch(in, (run + "/" + name).c_str(), IN_CREATE)] = name;
        } else if (name.find(".safetensors.tmp-") != std::string::npos && ++seen == k.nth_tmp) {
          if (k.delay_us) ::usleep(useconds_t(k.delay_us));
          ::kill(pid, SIGKILL);
          killed = true;
        }
      }
    }
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!killed && k.at_seconds > 0 && t >= k.at_seconds) {
      ::kill(pid, SIGKILL);
      killed = true;
    }
  }
  ::close(in);
  const int status = wait_for(pid);
  if (!(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)) {
    // It finished (or failed) just before the signal landed.
    REQUIRE_MESSAGE((WIFEXITED(status) && WEXITSTATUS(status) == 0), "train failed; see " << run << ".log");
    return false;
  }
  return true;
}

// Every checkpoint of RUN opens, validates and reads completely; returns their epochs by path.
std::map<std::string, int64_t> check_checkpoints(const std::string& run) {
  std::map<std::string, int64_t> epochs;
  for (auto& e : fs::recursive_directory_iterator(run)) {
    const std::string p = e.path().string();
    if (e.path().extension() != ".safetensors") continue;
    CAPTURE(p);
    mg::nn::SafetensorsReader r(p);  // throws on any damage
    CHECK(r.metadata("format") == "meshgrad-checkpoint-1");
    CHECK(!r.entries().empty());
    for (auto& [name, ent] : r.entries()) {
      std::vector<unsigned char> buf(ent.end - ent.begin);
      r.read(name, ent.dtype, ent.shape, buf.data());
    }
    epochs[fs::relative(e.path(), run).string()] = std::stoll(r.metadata("epoch"));
  }
  return epochs;
}

bool same_tensors(const std::string& a, const std::string& b) {
  mg::nn::SafetensorsReader ra(a), rb(b);
  if (ra.entries().size() != rb.entries().size()) return false;
  for (auto& [name, ea] : ra.entries()) {
    if (!rb.has(name)) return false;
    const auto& eb = rb.entry(name);
    if (ea.dtype != eb.dtype || ea.shape != eb.shape) return false;
    std::vector<unsigned char> x(ea.end - ea.begin), y(eb.end - eb.begin);
    ra.read(name, ea.dtype, ea.shape, x.data());
    rb.read(name, eb.dtype, eb.shape, y.data());
    if (x != y) return false;
  }
  return ra.metadata("epoch") == rb.metadata("epoch") && ra.metadata("step") == rb.metadata("step");
}

}  // namespace

TEST_CASE("models: a run killed with SIGKILL mid-checkpoint and resumed ends bit-identical to an uninterrupted one") {
  const std::string root = mg::test::models_tmp();
  const std::string cfg = mg::test::write_config(mg::test::tiny_config(3), "kill.json");
  const std::string ref = root + "/kill-ref", run = root + "/kill-run";
  const auto t_ref = std::chrono::steady_clock::now();
  REQUIRE_FALSE(run_round(cfg, ref, false, {}));
  const double ref_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_ref).count();

  // Checkpoint writes per epoch: last and sometimes best; kill on several of them and in between.
  std::mt19937 gen(9);
  std::vector<Kill> plan = {{1, 0, 0}, {2, 0, 0}, {1, 300, 0}, {3, 0, 0}, {2, 2000, 0}, {1, 0, 0}};
  for (int i = 0; i < 4; ++i)
    plan.push_back({0, 0, std::uniform_real_distribution<double>(0.05, 0.6 * ref_seconds)(gen)});
  int kills = 0, mid_write = 0, rounds = 0;
  std::map<std::string, int64_t> before;
  bool done = false;
  for (size_t i = 0; i < plan.size() + 200 && !done; ++i) {
    const Kill k = i < plan.size() ? plan[i] : Kill{};
    done = !run_round(cfg, run, rounds > 0, k);
    ++rounds;
    if (!done) {
      ++kills;
      for (auto& e : fs::recursive_directory_iterator(run))
        if (e.path().filename().string().find(".tmp-") != std::string::npos) {
          ++mid_write;  // the kill left a half-written temporary: it hit a checkpoint write
          break;
        }
    }
    // (a) the last good checkpoints always load, and no checkpoint ever goes back in time.
    auto now = check_checkpoints(run);
    for (auto& [p, e] : before) {
      REQUIRE_MESSAGE(now.count(p), p << " disappeared after kill " << kills);
      CHECK_MESSAGE(now[p] >= e, p << " went from epoch " << e << " to " << now[p]);
    }
    before = now;
  }
  REQUIRE(done);
  MESSAGE(kills << " kills (" << mid_write << " during a checkpoint write) over " << rounds
                << " rounds; uninterrupted run " << ref_seconds << " s");
  CHECK(kills >= 6);
  CHECK(mid_write >= 2);
  // (b) every checkpoint of the resumed run equals the uninterrupted run's, bit for bit.
  int compared = 0;
  for (auto& e : fs::recursive_directory_iterator(ref)) {
    if (e.path().extension() != ".safetensors") continue;
    const std::string rel = fs::relative(e.path(), ref).string();
    CAPTURE(rel);
    REQUIRE(fs::exists(run + "/" + rel));
    CHECK(same_tensors(e.path().string(), run + "/" + rel));
    ++compared;
  }
  CHECK(compared >= 9);  // last + best of four stages, and final
}
