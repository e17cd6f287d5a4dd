// ChebConv forward+backward time and the effective bandwidth of its sparse part on the ICT face
// graph (V = 9409), and Linear forward+backward GFLOP/s. Writes the "layers" section of bench/RESULTS.md.
//   build/bench/bench_layers [--reps N]     (build with -DMESHGRAD_BUILD_BENCH=ON; runs on 2 threads)
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "autograd/autograd.hpp"
#include "layers/cheb_conv.hpp"
#include "layers/linear.hpp"
#include "mesh/graph.hpp"
#include "mesh/io.hpp"
#include "bench_sparse.hpp"
#include "bench_util.hpp"
#include "results_md.hpp"

using namespace mg;

namespace {

// One warm-up run (first touch, caches), then the median of `reps` timed runs.
template <typename F>
double median_seconds(int reps, F&& f) {
  return bench::median(bench::time_runs(1, reps, f));
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 7;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::string(argv[i]) == "--reps") reps = std::max(1, std::atoi(argv[i + 1]));
  omp_set_num_threads(2);
  const std::string obj = std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face/neutral.obj";
  mesh::Mesh m = mesh::read_mesh(obj);
  Csr<double> A = mesh::adjacency(int(m.V.rows()), m.F);
  Csr<double> L = mesh::normalized_laplacian(A);
  auto g = std::make_shared<const nn::ChebGraph<float>>(mesh::scaled_laplacian(L, mesh::lambda_max(L)).cast<float>());
  const int64_t V = g->vertices(), nnz = g->op->nnz(), K = 3;
  std::printf("graph: V = %lld, nnz = %lld (%.2f per row), symmetric %d\n", (long long)V, (long long)nnz,
              double(nnz) / double(V), int(g->symmetric));

  std::string md =
      "ChebConv K = 3 (F -> F), ICT face graph V = " + std::to_string(V) + " (nnz " + std::to_string(nnz) +
      "), float32, 2 threads, median of " + std::to_string(reps) + " runs.\n" +
      "Sparse part = the kernels of one layer forward + backward on preallocated buffers, in each "
      "evaluation order (bench/bench_sparse.hpp); effective bandwidth = the bytes they must move (13 or 14 "
      "passes over a V*B*F slot + the CSR arrays per product, neighbour gathers counted once) / time. "
      "Layer = the whole tape node forward + backward (GEMMs, bias, allocation); F -> F layers run theta "
      "first by default.\n\n"
      "| F | B | sparse theta first ms (GB/s) | sparse expand first ms (GB/s) | layer theta first ms | layer "
      "expand first ms | 2-thread speedup check |\n|---|---|---|---|---|---|---|\n";
  for (int64_t F : {64, 128})
    for (int64_t B : {1, 16}) {
      const double speedup = bench::spin_check_ratio();
      const bench::SparseTiming st = bench::time_sparse(*g, B, F, true, reps);
      const bench::SparseTiming se = bench::time_sparse(*g, B, F, false, reps);
      nn::ParamStore<float> store;
      ag::Rng rng(1);
      nn::ChebConv<float> conv(store, "bench.cheb", g, F, F, K, nn::BiasKind::PerChannel, rng);
      ag::Var<float> x = ag::parameter(ag::randn<float>({B, V, F}, rng));
      ag::Tensor<float> w = ag::randn<float>({B, V, F}, rng);
      double t_layer[2];
      for (nn::ChebOrder order : {nn::ChebOrder::ThetaFirst, nn::ChebOrder::ExpandFirst})
        t_layer[order == nn::ChebOrder::ExpandFirst] = median_seconds(reps, [&] {
          auto y = nn::cheb_conv(g, x, conv.theta().var(), conv.bias().var(), nn::BiasKind::PerChannel, order);
          ag::backward(ag::sum(ag::mul(y, ag::constant(w))));
        });
      std::printf(
          "F %3lld B %2lld: sparse theta first %.3f ms (%.1f GB/s), expand first %.3f ms (%.1f GB/s); layer %.3f / "
          "%.3f ms, speedup check %.2f\n",
          (long long)F, (long long)B, 1e3 * st.seconds, st.gbs(), 1e3 * se.seconds, se.gbs(), 1e3 * t_layer[0],
          1e3 * t_layer[1], speedup);
      char row[240];
      std::snprintf(row, sizeof row, "| %lld | %lld | %.3f (%.1f) | %.3f (%.1f) | %.2f | %.2f | %.2f |\n", (long long)F,
                    (long long)B, 1e3 * st.seconds, st.gbs(), 1e3 * se.seconds, se.gbs(), 1e3 * t_layer[0],
                    1e3 * t_layer[1], speedup);
      md += row;
    }

  md += "\nLinear forward + backward (3 GEMMs of 2*B*in*out FLOP each), float32, 2 threads:\n\n"
        "| B | in | out | ms | GFLOP/s |\n|---|---|---|---|---|\n";
  struct Shape3 {
    int64_t B, in, out;
  };
  for (Shape3 s : {Shape3{16, 3 * 9409, 300}, Shape3{16, 300, 9 * 9409}, Shape3{256, 1024, 1024}}) {
    nn::ParamStore<float> store;
    ag::Rng rng(2);
    nn::Linear<float> lin(store, "bench.dense", s.in, s.out, rng);
    ag::Var<float> x = ag::parameter(ag::randn<float>({s.B, s.in}, rng));
    ag::Tensor<float> w = ag::randn<float>({s.B, s.out}, rng);
    const double t = median_seconds(reps, [&] { ag::backward(ag::sum(ag::mul(lin(x), ag::constant(w)))); });
    const double gflops = 3.0 * 2.0 * double(s.B * s.in * s.out) / t / 1e9;
    std::printf("Linear B %lld %lld -> %lld: %.3f ms, %.1f GFLOP/s\n", (long long)s.B, (long long)s.in,
                (long long)s.out, 1e3 * t, gflops);
    char row[200];
    std::snprintf(row, sizeof row, "| %lld | %lld | %lld | %.3f | %.1f |\n", (long long)s.B, (long long)s.in,
                  (long long)s.out, 1e3 * t, gflops);
    md += row;
  }
  md += "\nMeasured " + bench::utc_stamp() + " on " + bench::machine_description() +
        ". Command: `build-bench/bench/bench_layers --reps " + std::to_string(reps) + "`.\n";
  bench::update_results_section(std::string(MESHGRAD_SOURCE_DIR) + "/bench/RESULTS.md", "layers", md);
  return 0;
}
