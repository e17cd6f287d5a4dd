// `meshgrad prepare` throughput on the full-resolution embedded dataset: synth 20 identities ×
// 10 expressions at 9409 vertices, then prepare it (read, DR of every mesh, targets, 100 augmented
// identities, statistics, write). Reports meshes per second of prepare (and of synth, for scale).
// Writes the "prepare" section of bench/RESULTS.md.
#include <chrono>
#include <ctime>
#include <fstream>
#include <cstdio>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "models/data/prepare.hpp"
#include "models/data/synth.hpp"
#include "results_md.hpp"

int main(int argc, char** argv) {
  const int threads = argc > 1 ? std::atoi(argv[1]) : 2;
  const int N = 20, E = 10, A = 100;
  auto scratch = std::filesystem::temp_directory_path() / ("meshgrad-bench-prepare-" + std::to_string(::getpid()));
  std::filesystem::create_directories(scratch);
  mg::data::SynthOptions s;
  s.out = (scratch / "data").string();
  s.model_dir = std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face";
  s.identities = N;
  s.expressions = E;
  s.threads = threads;
  s.quiet = true;
  auto sr = mg::data::synthesize(s);

  mg::data::PrepareOptions p;
  p.data = s.out;
  p.out = (scratch / "prep").string();
  p.augment = A;
  p.threads = threads;
  p.quiet = true;
  auto t0 = std::chrono::steady_clock::now();
  std::clock_t c0 = std::clock();
  auto pr = mg::data::prepare(p);
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;  // all threads; robust to a busy machine
  std::string load;
  std::getline(std::ifstream("/proc/loadavg"), load);
  std::filesystem::remove_all(scratch);

  char body[1600];
  std::snprintf(
      body, sizeof body,
      "`bench_prepare %d` on %s\n\n"
      "| step | items | seconds | throughput |\n|---|---|---|---|\n"
      "| synth (%d identities x %d expressions, %d vertices, deformation transfer) | %d meshes | %.2f | %.1f meshes/s |\n"
      "| prepare (read OBJ, DR encode, targets, %d augmented = decode + encode, stats, write) | %d meshes + %d augmented | %.2f | %.1f meshes/s |\n\n"
      "prepare used %.1f CPU seconds (%.1f meshes per CPU second); load average at the end: %s\n",
      threads, mg::bench::machine_description().c_str(), N, E, sr.vertices, N * E, sr.seconds, N * E / sr.seconds, A,
      pr.meshes, pr.augmented, secs, pr.meshes / secs, cpu, pr.meshes / cpu, load.c_str());
  std::fputs(body, stdout);
  mg::bench::update_results_section("bench/RESULTS.md", "prepare", body);
  return 0;
}
