#pragma once
// What the fault tests (run lock, disk faults, kills) share: a scratch folder per test binary, the
// CLI run in the foreground (exit code, stderr) or spawned in the background (a PID to kill), a
// tiny synthesised and prepared dataset with the smoke config, and a check that every file of an
// output folder is whole (each opens and reads completely through its own reader).
#include <doctest/doctest.h>

#include <chrono>
#include <cstdlib>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <spawn.h>
#include <string>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "autograd/base/npy.hpp"
#include "layers/safetensors.hpp"
#include "mesh/io.hpp"

extern char** environ;

namespace mg::test::fault {

namespace fs = std::filesystem;

// Removed when the test process exits: each test case's runs, PREPs and references take about
// 30 MB. The path is never freed, so the exit handler cannot outlive it.
inline const std::string& root() {
  static const std::string* r = [] {
    fs::path p = fs::temp_directory_path() / ("meshgrad-fault-cli-" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    auto* s = new std::string(p.string());
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(root(), ec);
    });
    return s;
  }();
  return *r;
}

inline std::string file_bytes(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Starts the program all[0] with arguments all[1..] in the background with `env` ("NAME=value")
// added to the environment; its stdout and stderr go to `log`.
inline pid_t spawn_program(const std::vector<std::string>& all, const std::string& log,
                           const std::vector<std::string>& env = {}) {
  std::vector<char*> argv, envp;
  for (auto& a : all) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::vector<std::string> env_all(env);
  for (char** e = environ; *e; ++e) env_all.emplace_back(*e);
  for (auto& e : env_all) envp.push_back(const_cast<char*>(e.c_str()));
  envp.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  REQUIRE(rc == 0);
  return pid;
}

// Starts `meshgrad ARGS...` in the background (as spawn_program).
inline pid_t spawn_cli(const std::vector<std::string>& args, const std::string& log,
                       const std::vector<std::string>& env = {}) {
  std::vector<std::string> all = {MESHGRAD_CLI};
  all.insert(all.end(), args.begin(), args.end());
  return spawn_program(all, log, env);
}

// The exit code of a finished child, or -signal when a signal ended it.
inline int wait_code(pid_t pid) {
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

struct Run {
  int code;
  std::string err;
};

// Runs the program all[0] with arguments all[1..] to completion, its output in root()/NAME.log.
inline Run run_program(const std::vector<std::string>& all, const std::string& name,
                       const std::vector<std::string>& env = {}) {
  const std::string log = root() + "/" + name + ".log";
  const int code = wait_code(spawn_program(all, log, env));
  return {code, file_bytes(log)};
}

// Runs the CLI to completion with `env` added; returns its exit code and output.
inline Run cli(const std::vector<std::string>& args, const std::vector<std::string>& env = {}) {
  std::vector<std::string> all = {MESHGRAD_CLI};
  all.insert(all.end(), args.begin(), args.end());
  return run_program(all, "cli", env);
}

// Runs `meshgrad ARGS` through the shell, ARGS one command line quoted as the shell wants; returns
// its exit code and what it wrote on stderr (its stdout is dropped).
inline Run cli_shell(const std::string& args) {
  const std::string err = root() + "/cli-shell.stderr";
  const int status = std::system((std::string(MESHGRAD_CLI) + " " + args + " > /dev/null 2> '" + err + "'").c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, file_bytes(err)};
}

inline const std::string& source_dir() {
  static const std::string s = MESHGRAD_SOURCE_DIR;
  return s;
}

// 4 identities x 2 expressions at 300 vertices, synthesised once per test binary.
inline const std::string& synth_data() {
  static const std::string d = [] {
    const std::string out = root() + "/synth";
    Run s = cli({"synth", "--out", out, "--identities", "4", "--expressions", "2", "--vertices", "300", "--seed", "2",
                 "--quiet", "--model", source_dir() + "/data/ict-face"});
    REQUIRE_MESSAGE(s.code == 0, s.err);
    return out;
  }();
  return d;
}

inline std::vector<std::string> prepare_args(const std::string& out) {
  return {"prepare", "--data", synth_data(), "--layout", "fwh", "--out", out, "--test-identities", "1", "--quiet"};
}

inline const std::string& tiny_prep() {
  static const std::string p = [] {
    const std::string out = root() + "/prep";
    Run r = cli(prepare_args(out));
    REQUIRE_MESSAGE(r.code == 0, r.err);
    return out;
  }();
  return p;
}

// configs/smoke.json (all four stages) with `epochs` epochs in every stage.
inline std::string smoke_config(int epochs) {
  std::ifstream in(source_dir() + "/configs/smoke.json");
  nlohmann::json j = nlohmann::json::parse(in);
  for (auto& [name, stage] : j["train"]["stages"].items()) stage["epochs"] = epochs;
  const std::string path = root() + "/smoke-" + std::to_string(epochs) + ".json";
  std::ofstream(path) << j.dump(2);
  return path;
}

inline std::vector<std::string> train_args(const std::string& prep, const std::string& cfg, const std::string& run,
                                           bool resume) {
  std::vector<std::string> a = {"train", "--prep", prep, "--config", cfg, "--out", run, "--quiet", "--threads", "1"};
  if (resume) a.push_back("--resume");
  return a;
}

// Every regular file under dir and its bytes.
inline std::map<std::string, std::string> snapshot(const std::string& dir) {
  std::map<std::string, std::string> s;
  for (auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) s[fs::relative(e.path(), dir).string()] = file_bytes(e.path().string());
  return s;
}

// final.safetensors of the uninterrupted two-epoch smoke run, trained once per test binary: what
// a run that met a fault must end with after --resume.
inline const std::string& reference_final() {
  static const std::string f = [] {
    const std::string run = root() + "/run-reference";
    Run r = cli(train_args(tiny_prep(), smoke_config(2), run, false));
    REQUIRE_MESSAGE(r.code == 0, r.err);
    return file_bytes(run + "/final.safetensors");
  }();
  return f;
}

// final.safetensors of the smoke run trained one epoch a stage, then resumed with two: the
// history of a run whose second-epoch writes met a fault and was resumed afterwards.
inline const std::string& resumed_reference_final() {
  static const std::string f = [] {
    const std::string run = root() + "/run-resumed-reference";
    Run one = cli(train_args(tiny_prep(), smoke_config(1), run, false));
    REQUIRE_MESSAGE(one.code == 0, one.err);
    Run two = cli(train_args(tiny_prep(), smoke_config(2), run, true));
    REQUIRE_MESSAGE(two.code == 0, two.err);
    return file_bytes(run + "/final.safetensors");
  }();
  return f;
}

// "" when every regular file under `dir` is whole: no temporary left behind (unless
// `temporaries` counts them: a killed writer leaves them), and each file of a kind meshgrad writes
// opens and reads completely; else what is wrong with the first bad one.
inline std::string not_whole(const std::string& dir, int* temporaries = nullptr) {
  for (auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string p = e.path().string(), ext = e.path().extension().string(), name = e.path().filename().string();
    if (name.find(".tmp-") != std::string::npos) {
      if (!temporaries) return p + ": a temporary file was left behind";
      ++*temporaries;
      continue;
    }
    try {
      if (ext == ".safetensors") {
        mg::nn::SafetensorsReader r(p);
        for (auto& [t, ent] : r.entries()) {
          std::vector<unsigned char> buf(ent.end - ent.begin);
          r.read(t, ent.dtype, ent.shape, buf.data());
        }
      } else if (ext == ".npy") {
        mg::read_npy<double>(p);
      } else if (ext == ".obj") {
        mg::mesh::read_mesh(p);
      } else if (ext == ".json") {
        if (!nlohmann::json::accept(file_bytes(p))) return p + ": not valid JSON";
      } else if (ext == ".jsonl") {
        std::istringstream in(file_bytes(p));
        for (std::string line; std::getline(in, line);)
          if (!nlohmann::json::accept(line)) return p + ": a line is not valid JSON";
      } else if (ext == ".png") {
        if (file_bytes(p).compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) return p + ": not a PNG";
      }
    } catch (const std::exception& ex) { return p + ": " + ex.what(); }
  }
  return "";
}

// Polls until `path` exists (true) or `seconds` pass (false).
inline bool wait_for_file(const std::string& path, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (fs::exists(path)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return fs::exists(path);
}

}  // namespace mg::test::fault
