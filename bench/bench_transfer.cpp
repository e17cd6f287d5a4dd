// Deformation transfer throughput on the ICT face (9409 vertices, 18460 triangles), 2 threads:
// one factorisation per target identity, then transfers of many expressions (one back-solve each).
// Writes the "transfer" section of bench/RESULTS.md.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>

#include <omp.h>

#include "autograd/base/npy.hpp"
#include "mesh/deformation_transfer.hpp"
#include "mesh/io.hpp"
#include "mesh/metrics.hpp"
#include "results_md.hpp"

using namespace mg::mesh;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Vertices plus_offset(const Vertices& V, const mg::NpyArray<float>& offsets, int k, double w) {
  Vertices out = V;
  const float* p = offsets.data.data() + size_t(k) * V.size();
  for (long i = 0; i < V.size(); ++i) out.data()[i] += w * p[i];
  return out;
}

}  // namespace

int main() {
  omp_set_num_threads(2);
  const std::string dir = std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face/";
  const Mesh neutral = read_mesh(dir + "neutral.obj");
  const auto identity = mg::read_npy<float>(dir + "identity.npy");
  const auto expression = mg::read_npy<float>(dir + "expression.npy");
  const int n_expr = static_cast<int>(expression.shape[0]);
  const Vertices person = plus_offset(plus_offset(neutral.V, identity, 0, 1.0), identity, 1, -1.0);

  std::vector<Vertices> exprs;
  for (int e = 0; e < n_expr; ++e) exprs.push_back(plus_offset(neutral.V, expression, e, 1.0));

  // The machine is shared: report the median of per-item times, which ignores stalls.
  double checksum = 0.0;
  std::vector<double> factor_t, grad_t, solve_t, pair_t;
  for (int r = 0; r < 5; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const DeformationTransfer probe(person, neutral.F);
    factor_t.push_back(seconds_since(t0));
    checksum += probe.vertex_count();
  }
  const DeformationTransfer dt(person, neutral.F);
  std::vector<SourceGradients> grads;
  for (const Vertices& e : exprs) {
    const auto t0 = std::chrono::steady_clock::now();
    grads.push_back(source_gradients(neutral.V, e, neutral.F));
    grad_t.push_back(seconds_since(t0));
  }
  for (const SourceGradients& g : grads) {
    const auto t0 = std::chrono::steady_clock::now();
    checksum += dt.transfer(g)(0, 0);
    solve_t.push_back(seconds_since(t0));
  }
  for (const Vertices& e : exprs) {
    const auto t0 = std::chrono::steady_clock::now();
    checksum += dt.transfer(neutral.V, e)(0, 0);
    pair_t.push_back(seconds_since(t0));
  }
  const double factor_s = median_of(factor_t), grad_s = median_of(grad_t), solve_s = median_of(solve_t),
               pair_s = median_of(pair_t);

  std::string load;  // the machine is shared: record how busy it was
  std::getline(std::ifstream("/proc/loadavg"), load);
  load = load.substr(0, load.find(' ', load.find(' ', load.find(' ') + 1) + 1));  // 1, 5, 15 min
  char body[1024];
  std::snprintf(body, sizeof body,
                "Deformation transfer, ICT face (V = %ld, F = %ld), 2 threads, %d expressions onto one identity; "
                "median time per item.\n\n"
                "| step | time | rate |\n|---|---|---|\n"
                "| factor the target (once per identity) | %.1f ms | %.1f /s |\n"
                "| source gradients (once per expression) | %.2f ms | %.0f /s |\n"
                "| transfer from precomputed gradients | %.2f ms | %.0f transfers/s |\n"
                "| transfer from a source pair | %.2f ms | %.0f transfers/s |\n\n"
                "Machine: %s; load average %s (numbers scale with the load). Checksum %.6g.\n",
                long(neutral.V.rows()), long(neutral.F.rows()), n_expr, 1e3 * factor_s, 1.0 / factor_s, 1e3 * grad_s,
                1.0 / grad_s, 1e3 * solve_s, 1.0 / solve_s, 1e3 * pair_s, 1.0 / pair_s,
                mg::bench::machine_description().c_str(), load.c_str(), checksum);
  std::fputs(body, stdout);
  mg::bench::update_results_section("bench/RESULTS.md", "transfer", body);
  return 0;
}
