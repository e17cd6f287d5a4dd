// DR encode and decode throughput on the ICT face (9409 vertices): meshes per second on 1 and 2
// threads, median of 7 repetitions of all 53 expressions. Decode is timed as the default (refined,
// DecodeOptions{}) and as the plain least-squares solve (iterations = 0). Writes the "dr" section
// of bench/RESULTS.md.
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <omp.h>

#include "autograd/base/npy.hpp"
#include "bench_util.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "mesh/io.hpp"
#include "results_md.hpp"

using namespace mg::mesh;
using mg::bench::Clock;
using mg::bench::seconds_since;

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
  const double t_ref = seconds_since(t0);
  t0 = Clock::now();
  DrDecoder dec(ref);
  const double t_fact = seconds_since(t0);
  const DecodeOptions refined;  // the default every caller gets
  DecodeOptions plain;
  plain.iterations = 0;

  std::string table =
      "| threads | encode meshes/s | decode meshes/s (default, " + std::to_string(refined.iterations) +
      " refinement steps) | decode_batch meshes/s (default, one mesh per thread) | decode meshes/s (plain solve) | 2-thread "
      "spin check (rate 2T / 1T) |\n|---|---|---|---|---|---|\n";
  std::vector<Features> feats(static_cast<size_t>(n));
  for (int threads : {1, 2}) {
    const double spin = mg::bench::spin_check_ratio();
    omp_set_num_threads(threads);
    std::vector<double> enc, dec_refined, dec_batch, dec_plain;
    double sink = 0;
    for (int rep = 0; rep < 7; ++rep) {
      t0 = Clock::now();
      for (int e = 0; e < n; ++e) feats[size_t(e)] = dr_encode(ref, meshes[size_t(e)]);
      enc.push_back(n / seconds_since(t0));
      t0 = Clock::now();
      for (int e = 0; e < n; ++e) sink += dec.decode(feats[size_t(e)], refined)(0, 0);
      dec_refined.push_back(n / seconds_since(t0));
      t0 = Clock::now();
      sink += dec.decode_batch(feats, refined).back()(0, 0);
      dec_batch.push_back(n / seconds_since(t0));
      t0 = Clock::now();
      for (int e = 0; e < n; ++e) sink += dec.decode(feats[size_t(e)], plain)(0, 0);
      dec_plain.push_back(n / seconds_since(t0));
    }
    char row[200];
    std::snprintf(row, sizeof row, "| %d | %.0f | %.0f | %.0f | %.0f | %.2f |\n", threads, mg::bench::median(enc),
                  mg::bench::median(dec_refined), mg::bench::median(dec_batch), mg::bench::median(dec_plain),
                  spin + 0 * sink);
    table += row;
    std::printf("%s", row);
  }
  char setup[200];
  std::snprintf(setup, sizeof setup,
                "\nOne-time per reference: DrReference %.1f ms, cotangent-Laplacian LDLT factorisation %.1f ms.\n",
                1e3 * t_ref, 1e3 * t_fact);
  std::string body =
      "## DR encode / decode (ICT face, 9409 vertices, " + std::to_string(n) +
      " expressions per repetition, median of 7)\n\n" + table + setup +
      "\nAim: decode >= 300 meshes/s, encode >= 150 meshes/s (2 threads). The default decode is the\n"
      "plain solve plus refinement steps (docs/dr.md), each one E_T + right-hand side + back-solve.\n\n"
      "Machine: " +
      mg::bench::machine_description() +
      "\n\nCommand: `cmake -B build -DMESHGRAD_BUILD_BENCH=ON && cmake --build build --target bench_dr && "
      "build/bench/bench_dr`\n";
  std::string load;
  std::getline(std::ifstream("/proc/loadavg"), load);
  body += "\nLoad average at the end of the run (shared machine; a 2T/1T spin ratio well below 2 or a load above\n"
          "2 means the 2-thread row measured the scheduler, not the code): `" +
          load + "`\n";
  std::printf("%s", setup);
  mg::bench::update_results_section(std::string(MESHGRAD_SOURCE_DIR) + "/bench/RESULTS.md", "dr", body);
  return 0;
}
