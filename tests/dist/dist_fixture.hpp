#pragma once
// What the two-rank tests share: `meshgrad train` under mpirun on loopback (oversubscribed, as
// root where CI runs as root), configs for a few steps of every stage, and readers for what the
// runs wrote (the parameters of a checkpoint, the loss terms of a log).
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <dirent.h>
#include <map>
#include <string>
#include <vector>

#include "layers/safetensors.hpp"
#include "tests/cli/fault_fixture.hpp"

namespace mg::test::dist {

using namespace mg::test::fault;

// mpirun -np N with the options of a single machine: shared memory between the ranks (no single
// copy through ptrace, which containers often forbid), waiting ranks yielding the core (ctest runs
// two tests at once on two cores).
//
// In the sanitizer build (ASAN_OPTIONS set, scripts/test.sh --sanitize) the ranks run without
// LeakSanitizer: OpenMPI's plugins are dlopen'ed and closed again in MPI_Finalize, so what they
// keep until exit is reported with "<unknown module>" frames that no suppression can name
// (docs/reliability.md, "What runs where"). ASan and UBSan stay on; the single-process suites
// leak-check the same training code.
inline std::vector<std::string> mpirun(int np) {
  std::vector<std::string> a = {MESHGRAD_MPIEXEC,
                                "--allow-run-as-root",
                                "--oversubscribe",
                                "--mca",
                                "btl",
                                "self,vader",
                                "--mca",
                                "btl_vader_single_copy_mechanism",
                                "none",
                                "--mca",
                                "mpi_yield_when_idle",
                                "1"};
  if (const char* asan = std::getenv("ASAN_OPTIONS"))
    a.insert(a.end(), {"-x", std::string("ASAN_OPTIONS=") + asan + ":detect_leaks=0"});
  a.insert(a.end(), {"-np", std::to_string(np)});
  return a;
}

// `mpirun -np N meshgrad ARGS...`, or plain `meshgrad ARGS...` for N = 0.
inline std::vector<std::string> launch(int np, const std::vector<std::string>& args) {
  std::vector<std::string> all = np > 0 ? mpirun(np) : std::vector<std::string>{};
  all.push_back(MESHGRAD_CLI);
  all.insert(all.end(), args.begin(), args.end());
  return all;
}

// The smoke config (all four stages) with `epochs` epochs and batch `batch` in every stage; e2e may
// take more epochs (a long last stage, for the kill tests).
inline std::string steps_config(int epochs, int batch, int e2e_epochs = -1) {
  std::ifstream in(source_dir() + "/configs/smoke.json");
  nlohmann::json j = nlohmann::json::parse(in);
  for (auto& [name, stage] : j["train"]["stages"].items()) {
    stage["epochs"] = name == "e2e" && e2e_epochs > 0 ? e2e_epochs : epochs;
    stage["batch"] = batch;
  }
  const std::string path = root() + "/steps-" + std::to_string(epochs) + "-" + std::to_string(batch) + "-" +
                           std::to_string(e2e_epochs) + ".json";
  std::ofstream(path) << j.dump(2);
  return path;
}

// Every tensor of a checkpoint as doubles, by name.
inline std::map<std::string, std::vector<double>> tensors(const std::string& path) {
  nn::SafetensorsReader r(path);
  std::map<std::string, std::vector<double>> out;
  for (auto& [name, e] : r.entries()) {
    int64_t n = 1;
    for (int64_t d : e.shape) n *= d;
    std::vector<double> v(static_cast<size_t>(n));
    if (e.dtype == "F32") {
      std::vector<float> f(static_cast<size_t>(n));
      r.read<float>(name, e.shape, f.data());
      for (size_t i = 0; i < f.size(); ++i) v[i] = f[i];
    } else {
      std::vector<int64_t> t(static_cast<size_t>(n));
      r.read<int64_t>(name, e.shape, t.data());
      for (size_t i = 0; i < t.size(); ++i) v[i] = double(t[i]);
    }
    out[name] = v;
  }
  return out;
}

// ‖a − b‖ / ‖a‖ over every tensor of two checkpoints holding the same names (Adam's state, when
// saved, included).
inline double relative_difference(const std::string& a, const std::string& b) {
  const auto ta = tensors(a), tb = tensors(b);
  REQUIRE(ta.size() == tb.size());
  double num = 0, den = 0;
  for (auto& [name, x] : ta) {
    const auto it = tb.find(name);
    REQUIRE(it != tb.end());
    REQUIRE(it->second.size() == x.size());
    for (size_t i = 0; i < x.size(); ++i) {
      num += (x[i] - it->second[i]) * (x[i] - it->second[i]);
      den += x[i] * x[i];
    }
  }
  return std::sqrt(num) / std::max(std::sqrt(den), 1e-300);
}

// Each epoch's record of a stage's log.jsonl.
inline std::vector<nlohmann::json> log_records(const std::string& run, const std::string& stage) {
  std::ifstream in(run + "/" + stage + "/log.jsonl");
  std::vector<nlohmann::json> out;
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  return out;
}

// The PID of rank `rank` among the children of `launcher` (mpirun starts a single machine's ranks
// itself), or -1 while it has not started.
inline pid_t rank_pid(pid_t launcher, int rank) {
  const std::string want = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
  DIR* d = ::opendir("/proc");
  pid_t found = -1;
  while (dirent* e = d ? ::readdir(d) : nullptr) {
    const pid_t pid = pid_t(std::atoi(e->d_name));
    if (pid <= 0) continue;
    std::ifstream stat("/proc/" + std::string(e->d_name) + "/stat");
    std::string line;
    std::getline(stat, line);
    const size_t close = line.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(line.substr(close + 2));
    char state;
    pid_t ppid = 0;
    rest >> state >> ppid;
    if (ppid != launcher) continue;
    const std::string env = file_bytes("/proc/" + std::string(e->d_name) + "/environ");
    for (size_t at = 0; at < env.size();) {
      const size_t end = env.find('\0', at);
      if (env.compare(at, (end == std::string::npos ? env.size() : end) - at, want) == 0) found = pid;
      if (end == std::string::npos) break;
      at = end + 1;
    }
  }
  if (d) ::closedir(d);
  return found;
}

}  // namespace mg::test::dist
