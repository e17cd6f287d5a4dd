// DR encode and decode throughput on the ICT face (9409 vertices): meshes per second on 1 and 2
// threads, median of 7 repetitions of all 53 expressions. Writes the "dr" section of bench/RESULTS.md.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <omp.h>

#include "autograd/npy.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "mesh/io.hpp"
#include "results_md.hpp"

using namespace mg::mesh;

namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// A 0.3 s FMA-ish loop; PERF-NOTES: if 2 threads are not faster than 1 the second core is missing.
double spin_rate(int threads) {
  omp_set_num_threads(threads);
  auto t0 = Clock::now();
  double total = 0;
#pragma omp parallel reduction(+ : total)
  {
    double x = 1.0;
    for (int i = 0; i < 30000000; ++i) x = x * 1.0000001 + 1e-9;
    total += x;
  }
  double s = std::chrono::duration<double>(Clock::now() - t0).count();
  return threads / s + 0 * total;
}

}  // namespace

int main() {
  const std::string dir = std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face/";
  const Mesh neutral = read_mesh(dir + "neutral.obj");
  const auto expr = mg::read_npy<float>(dir + "expression.npy", {-1, neutral.V.rows(), 3});
  const int n = int(expr.shape[0]);
  std::vector<Vertices> meshes(size_t(n), neutral.V);
  for (int e = 0; e < n; ++e)
    for (Eigen::Index i = 0; i < neutral.V.size(); ++i)
      meshes[size_t(e)].data()[i] += expr.data[size_t(e) * size_t(neutral.V.size()) + size_t(i)];

  auto t0 = Clock::now();
  DrReference ref = make_dr_reference(neutral.V, neutral.F);
  double t_ref = std::chrono::duration<double>(Clock::now() - t0).count();
  t0 = Clock::now();
  DrDecoder dec(ref);
  double t_fact = std::chrono::duration<double>(Clock::now() - t0).count();

  std::string table = "| threads | encode meshes/s | decode meshes/s | 2-thread spin check (rate 2T / 1T) |\n|---|---|---|---|\n";
  std::vector<Features> feats(static_cast<size_t>(n));
  for (int threads : {1, 2}) {
    double spin = spin_rate(2) / spin_rate(1);
    omp_set_num_threads(threads);
    std::vector<double> enc, decs;
    for (int rep = 0; rep < 7; ++rep) {
      t0 = Clock::now();
      for (int e = 0; e < n; ++e) feats[size_t(e)] = dr_encode(ref, meshes[size_t(e)]);
      enc.push_back(n / std::chrono::duration<double>(Clock::now() - t0).count());
      t0 = Clock::now();
      double sink = 0;
      for (int e = 0; e < n; ++e) sink += dec.decode(feats[size_t(e)])(0, 0);
      decs.push_back(n / std::chrono::duration<double>(Clock::now() - t0).count() + 0 * sink);
    }
    char row[160];
    std::snprintf(row, sizeof row, "| %d | %.0f | %.0f | %.2f |\n", threads, median(enc), median(decs), spin);
    table += row;
    std::printf("%s", row);
  }
  char setup[200];
  std::snprintf(setup, sizeof setup,
                "\nOne-time per reference: DrReference %.1f ms, cotangent-Laplacian LDLT factorisation %.1f ms.\n",
                1e3 * t_ref, 1e3 * t_fact);
  std::string body = "## DR encode / decode (ICT face, 9409 vertices, " + std::to_string(n) +
                     " expressions per repetition, median of 7)\n\n" + table + setup +
                     "\nAim: decode >= 300 meshes/s, encode >= 150 meshes/s (2 threads).\n\nMachine: " +
                     mg::bench::machine_description() +
                     "\n\nCommand: `cmake -B build -DMESHGRAD_BUILD_BENCH=ON && cmake --build build --target bench_dr && "
                     "build/bench/bench_dr`\n";
  std::string load;
  std::getline(std::ifstream("/proc/loadavg"), load);
  body += "\nLoad average at the end of the run (shared machine; a 2T/1T spin ratio well below 2 or a load above\n"
          "2 means the 2-thread row measured the scheduler, not the code): `" + load + "`\n";
  std::printf("%s", setup);
  mg::bench::update_results_section(std::string(MESHGRAD_SOURCE_DIR) + "/bench/RESULTS.md", "dr", body);
  return 0;
}
