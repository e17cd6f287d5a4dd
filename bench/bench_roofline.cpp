// Roofline context for the step benchmark: what this machine can do, and how close our kernels get.
//   - STREAM-style triad a = b + s c over 512 MiB double arrays (1 and 2 threads; best of reps,
//     as STREAM reports; bytes = 3 arrays, no write-allocate counted)
//   - FP32 GEMM rate of ag::gemm (OpenBLAS in the default build; Eigen's own for reference): 2048^3
//     and the ChebConv 128 -> 128 shape (V x 384 · 384 x 128, V = 9409),
//     plus the three GEMMs of a theta-first ChebConv 128 -> 128 and 64 -> 64 as the layer issues them (B = 16)
//   - our sparse Chebyshev kernels (one K = 3 layer, both evaluation orders) on the ICT face graph:
//     effective bandwidth = bytes they must move / time, as a fraction of the 2-thread triad.
//     Bytes: 5 slot passes forward (read T0, write T1; read T1, T0, write T2) + 8 backward
//     (G1 += 2 L^T G2: read G2, read/write G1; G0 -= G2: read/write G0; G0 += L^T G1: read G1,
//     read/write G0), a slot = V*B*F floats, neighbour gathers counted once; + the CSR per step.
//   - the same theta-first kernels with banded operators (row v's non-zeros within h rows of v,
//     h = 0, 1, 3, 6): what the slot passes alone cost (h = 0) and how the time grows with the
//     non-zeros a row when every gather hits L1.
//   - the roofline bound of every bench/compare.sh case (bench/roofline_bounds.hpp): the step's
//     own GEMM FLOPs at the 2-thread GEMM 2048^3 rate + the bytes it must move at the 2-thread triad.
// Writes the "roofline" section of bench/RESULTS.md.
//   build-bench/bench/bench_roofline [--reps N] [--no-write]
// --bounds FILE measures only the triad and GEMM rates on --threads and writes the cases' bounds
// as JSON lines (FILE "-": stdout) for bench/compare.sh and compare_table.py, and no RESULTS.md:
//   bench_roofline --bounds FILE [--cases "id exp fusion e2e cheb coma"] [--vertices "0 2000"]
//                  [--batches "1 16"] [--threads 2] [--reps N]
#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "autograd/tensor.hpp"
#include "bench_sparse.hpp"
#include "fma_peak.hpp"
#include "bench_util.hpp"
#include "layers/cheb_conv.hpp"
#include "mesh/graph.hpp"
#include "mesh/io.hpp"
#include "results_md.hpp"
#include "roofline_bounds.hpp"

using namespace mg;

namespace {

// Best GB/s of the triad on `threads` threads. Arrays are first touched by the same static
// partition that runs the triad, so each thread's pages are its own.
double triad_gbs(int threads, int reps, int64_t n, double* a, double* b, double* c) {
  const double s = 3.0;
  omp_set_num_threads(threads);
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) a[i] = 0.0, b[i] = 1.0, c[i] = 2.0;
  double best = 1e30;
  for (int r = 0; r < reps + 1; ++r) {  // the first run is warm-up
    auto t0 = bench::Clock::now();
    double* __restrict pa = a;
    const double* __restrict pb = b;
    const double* __restrict pc = c;
#pragma omp parallel for simd schedule(static)
    for (int64_t i = 0; i < n; ++i) pa[i] = pb[i] + s * pc[i];
    const double t = bench::seconds_since(t0);
    if (r > 0) best = std::min(best, t);
  }
  if (a[n / 2] != 7.0) std::fprintf(stderr, "triad check failed\n");
  return 3.0 * double(n) * sizeof(double) / best / 1e9;
}

using Mat = ag::RowMatrix<float>;

// Median GFLOP/s of C = A B with A m x k, B k x n: through ag::gemm (what the layers run; OpenBLAS
// in the default build), or through Eigen's own product and threads (for reference).
double gemm_gflops(int threads, int reps, int64_t m, int64_t k, int64_t n, bool eigen) {
  omp_set_num_threads(threads);
  Eigen::setNbThreads(threads);
  Mat A = Mat::Random(m, k), B = Mat::Random(k, n), C(m, n);
  auto t = bench::time_runs(1, reps, [&] {
    if (eigen) C.noalias() = A * B;
    else ag::gemm(C, A, B, false);
  });
  Eigen::setNbThreads(1);
  return 2.0 * double(m * k * n) / bench::median(t) / 1e9;
}

// Median GFLOP/s of the three products of one theta-first ChebConv Fin -> Fout (K = 3) forward +
// backward, as layers/cheb_conv_nodes.hpp issues them: U = x [Theta_0|Theta_1|Theta_2] and
// dx += dU W a group of meshes at a time (cheb_group), dTheta = x^T dU over the whole batch.
double theta_first_gemm_gflops(int reps, int64_t V, int64_t B, int64_t Fin, int64_t Fout, int64_t K = 3) {
  using CMap = Eigen::Map<const Mat>;
  const int64_t KF = K * Fout, R = B * V, G = nn::cheb_group(B, V, KF, sizeof(float));
  Mat X = Mat::Random(R, Fin), DU = Mat::Random(R, KF), cat = Mat::Random(Fin, KF), W = Mat::Random(KF, Fin);
  Mat U(G * V, KF), dX = Mat::Zero(R, Fin), dT(Fin, KF);
  auto t = bench::time_runs(1, reps, [&] {
    for (int64_t b0 = 0; b0 < B; b0 += G) {
      const int64_t rows = std::min(G, B - b0) * V;
      ag::gemm(U.topRows(rows), CMap(X.data() + b0 * V * Fin, rows, Fin), cat, false);
      ag::gemm(dX.middleRows(b0 * V, rows), CMap(DU.data() + b0 * V * KF, rows, KF), W, true);
    }
    ag::gemm(dT, X.transpose(), DU, false);
  });
  return 3 * 2.0 * double(R * Fin * KF) / bench::median(t) / 1e9;
}

std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0, double e = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, d, e);
  return buf;
}

// "a b,c" -> {a, b, c}: the lists compare.sh passes.
std::vector<std::string> words(std::string s) {
  std::replace(s.begin(), s.end(), ',', ' ');
  std::istringstream in(s);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}
std::vector<int> ints(const std::string& s) {
  std::vector<int> out;
  for (const std::string& w : words(s)) out.push_back(std::stoi(w));
  return out;
}

// The triad's best GB/s on `threads` threads (512 MiB double arrays, first touched by triad_gbs).
double measure_triad(int threads, int reps, int64_t n) {
  std::unique_ptr<double[]> a(new double[size_t(n)]), b(new double[size_t(n)]), c(new double[size_t(n)]);
  return triad_gbs(threads, reps, n, a.get(), b.get(), c.get());
}

// --bounds: the two limits on `threads`, then each case's bound, as JSON lines into `path`.
int write_bounds(const std::string& path, const std::vector<std::string>& cases, const std::vector<int>& vertices,
                 const std::vector<int>& batches, int threads, int reps) {
  const double spin = bench::spin_check_ratio();
  const int64_t n = int64_t(512) * 1024 * 1024 / int64_t(sizeof(double));
  bench::Limits m;
  m.threads = threads;
  m.triad_gbs = measure_triad(threads, reps, n);
  m.peak_gflops = bench::fma_peak_gflops(threads, reps);
  const double gemm2048 = gemm_gflops(threads, reps, 2048, 2048, 2048, false);
  std::fprintf(stderr, "bounds: spin %.2f, triad %.1f GB/s, FMA peak %.1f GFLOP/s (GEMM 2048^3 %.1f), %d thread(s)\n",
               spin, m.triad_gbs, m.peak_gflops, gemm2048, threads);
  omp_set_num_threads(threads);
  std::vector<nlohmann::json> lines{{{"roofline_machine", true},
                                     {"threads", threads},
                                     {"reps", reps},
                                     {"bound_spin", spin},
                                     {"peak_gflops", m.peak_gflops},
                                     {"gemm_2048_gflops", gemm2048},
                                     {"triad_gbs", m.triad_gbs},
                                     {"machine", bench::machine_description()},
                                     {"date", bench::utc_stamp()}}};
  for (auto& j : bench::case_bounds(cases, vertices, batches, m)) lines.push_back(std::move(j));
  std::ofstream file;
  if (path != "-") file.open(path);
  std::ostream& out = path == "-" ? std::cout : file;
  for (const auto& j : lines) out << j.dump() << "\n";
  out.flush();
  if (!out) {
    std::fprintf(stderr, "bench_roofline: cannot write %s\n", path.c_str());
    return 1;
  }
  return 0;
}

// `bench_roofline --layers`: the theta-first ChebConv layers' three products at V 9409, B 16 on
// `threads` threads against the FMA peak (issue 38's "products at >= 80 % of the FMA peak";
// MESHGRAD_GEMM=blas in the environment measures OpenBLAS's instead of ours).
int layer_products(int threads, int reps) {
  omp_set_num_threads(threads);
  const double peak = bench::fma_peak_gflops(threads, reps);
  std::printf("FMA peak, %d threads: %.1f GFLOP/s; kernel %s\n", threads, peak,
              std::getenv("MESHGRAD_GEMM") ? std::getenv("MESHGRAD_GEMM") : "auto");
  const int64_t layers[][3] = {{128, 128, 6}, {128, 128, 3}, {128, 64, 3}, {64, 64, 3}, {256, 128, 3}};
  for (const auto& l : layers) {
    const double g = theta_first_gemm_gflops(reps, 9409, 16, l[0], l[1], l[2]);
    std::printf("ChebConv %lld->%lld K %lld theta first, its 3 GEMMs, V 9409 B 16: %.1f GFLOP/s (%.0f %% of the FMA peak)\n",
                (long long)l[0], (long long)l[1], (long long)l[2], g, 100.0 * g / peak);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) try {
  int reps = 5, threads = 2;
  bool write = true, layers = false;
  std::string bounds, cases = "id exp fusion e2e cheb coma", vertices = "0 2000", batches = "1 16";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has = i + 1 < argc;
    if (a == "--reps" && has) reps = std::max(1, std::atoi(argv[++i]));
    else if (a == "--no-write") write = false;
    else if (a == "--layers") layers = true;
    else if (a == "--bounds" && has) bounds = argv[++i];
    else if (a == "--cases" && has) cases = argv[++i];
    else if (a == "--vertices" && has) vertices = argv[++i];
    else if (a == "--batches" && has) batches = argv[++i];
    else if (a == "--threads" && has) threads = std::max(1, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr, "usage: bench_roofline [--reps N] [--no-write]\n"
                           "       bench_roofline --layers [--threads T] [--reps N]\n"
                           "       bench_roofline --bounds FILE [--cases LIST] [--vertices LIST] [--batches LIST] "
                           "[--threads T] [--reps N]\n");
      return 2;
    }
  }
  if (layers) return layer_products(threads, reps);
  if (!bounds.empty()) return write_bounds(bounds, words(cases), ints(vertices), ints(batches), threads, reps);
  const double spin = bench::spin_check_ratio();
  std::printf("spin check (2T/1T rate): %.2f\n", spin);

  const int64_t n = int64_t(512) * 1024 * 1024 / int64_t(sizeof(double));
  double triad[3] = {0, 0, 0};
  for (int th : {1, 2}) {
    triad[th] = measure_triad(th, reps, n);
    std::printf("triad %d thread(s): %.1f GB/s\n", th, triad[th]);
  }

  struct G {
    const char* what;
    int64_t m, k, n;
    bool eigen;
  };
#ifdef MESHGRAD_OPENBLAS
  const char* ours = "FP32 GEMM, ag::gemm (OpenBLAS) ";
#else
  const char* ours = "FP32 GEMM, ag::gemm (Eigen) ";
#endif
  const G gemms[] = {{"2048 x 2048 · 2048 x 2048", 2048, 2048, 2048, false},
                     {"ChebConv 128->128, B = 1: 9409 x 384 · 384 x 128", 9409, 384, 128, false},
                     {"2048 x 2048 · 2048 x 2048", 2048, 2048, 2048, true}};
  double gemm[3][3] = {};
  for (int g = 0; g < 3; ++g)
    for (int th : {1, 2}) {
      gemm[g][th] = gemm_gflops(th, reps, gemms[g].m, gemms[g].k, gemms[g].n, gemms[g].eigen);
      std::printf("GEMM%s %s, %d thread(s): %.1f GFLOP/s\n", gemms[g].eigen ? " (Eigen)" : "", gemms[g].what, th,
                  gemm[g][th]);
    }
  omp_set_num_threads(2);
  const int64_t layer_shapes[][2] = {{128, 128}, {64, 64}};
  double layer_gemm[2];
  for (int l = 0; l < 2; ++l) {
    layer_gemm[l] = theta_first_gemm_gflops(reps, 9409, 16, layer_shapes[l][0], layer_shapes[l][1]);
    std::printf("ChebConv %lld->%lld theta first, its 3 GEMMs, V = 9409, B = 16, 2 threads: %.1f GFLOP/s\n",
                (long long)layer_shapes[l][0], (long long)layer_shapes[l][1], layer_gemm[l]);
  }

  mesh::Mesh m = mesh::read_mesh(std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face/neutral.obj");
  Csr<double> L = mesh::normalized_laplacian(mesh::adjacency(int(m.V.rows()), m.F));
  nn::ChebGraph<float> g(mesh::scaled_laplacian(L, mesh::lambda_max(L)).cast<float>());
  const int64_t V = g.vertices(), nnz = g.op->nnz();

  std::string md = "Measured " + bench::utc_stamp() + " by `bench_roofline --reps " + std::to_string(reps) + "` on " +
                   bench::machine_description() +
                   "; 1- vs 2-thread FMA spin check before the run: " + fmt("%.2f", spin) +
                   " (about 2 = both cores free).\n\n" + "| machine limit | 1 thread | 2 threads |\n|---|---|---|\n" +
                   fmt("| STREAM-style triad, 512 MiB double arrays (best of %g) | %.1f GB/s | %.1f GB/s |\n", reps,
                       triad[1], triad[2]);
  for (int k = 0; k < 3; ++k)
    md += std::string("| ") + (gemms[k].eigen ? "FP32 GEMM, Eigen 3.4's own product and threads " : ours) +
          gemms[k].what + fmt(" | %.1f GFLOP/s | %.1f GFLOP/s |\n", gemm[k][1], gemm[k][2]);
  for (int l = 0; l < 2; ++l)
    md +=
        fmt("| ChebConv %g -> %g (theta first), its three GEMMs as the layer issues them, V = 9409, B = 16 (U and dx a "
            "mesh at a time, dTheta over the batch) | | %.1f GFLOP/s (%.0f %% of GEMM 2048^3) |\n",
            double(layer_shapes[l][0]), double(layer_shapes[l][1]), layer_gemm[l], 100.0 * layer_gemm[l] / gemm[0][2]);
  md += "\nOur sparse Chebyshev kernels (one K = 3 layer forward + backward, each evaluation order), ICT face graph "
        "V = " +
        std::to_string(V) + " (nnz " + std::to_string(nnz) + "), 2 threads, median of " + std::to_string(reps) +
        "; effective bandwidth = the slot passes + CSR reads they must make / time (bench/bench_sparse.hpp):\n\n"
        "| F | B | order | fwd+bwd ms | effective GB/s | fraction of the 2-thread triad |\n|---|---|---|---|---|---|\n";
  for (int64_t F : {64, 128})
    for (int64_t B : {1, 16}) {
      for (bool theta_first : {true, false}) {
        const bench::SparseTiming t = bench::time_sparse(g, B, F, theta_first, reps);
        const char* order = theta_first ? "theta first" : "expand first";
        std::printf("cheb F %lld B %lld %s: %.3f ms, %.1f GB/s (%.0f %% of triad)\n", (long long)F, (long long)B, order,
                    1e3 * t.seconds, t.gbs(), 100.0 * t.gbs() / triad[2]);
        md += fmt("| %g | %g | ", double(F), double(B)) + order +
              fmt(" | %.3f | %.1f | %.0f %% |\n", 1e3 * t.seconds, t.gbs(), 100.0 * t.gbs() / triad[2]);
      }
    }
  md += "\nWhen the working set fits in L2/L3 (B = 1) the kernels can exceed the DRAM triad; the fraction is then "
        "a cache effect, not a DRAM figure.\n";

  // The same kernels and buffers with a banded operator: row v's non-zeros are the rows within
  // `half` of it, so every gather is an L1 hit. half = 0 is the diagonal (no gathers at all: what
  // the slot passes alone cost); half = 3 has the ICT graph's 7 non-zeros a row. If the band ran
  // much faster than the ICT graph, the vertex order (gather locality) would be what bounds the
  // kernels; the time growing with the non-zeros instead says the gathers' arithmetic is, as it
  // does not overlap the streaming (bench/README.md).
  auto banded = [V](int64_t half) {
    std::vector<Csr<float>::Entry> band;
    for (int64_t v = 0; v < V; ++v)
      for (int64_t j = std::max<int64_t>(0, v - half); j <= std::min<int64_t>(V - 1, v + half); ++j)
        band.push_back({v, int32_t(j), 0.5f / float(2 * half + 1)});
    return nn::ChebGraph<float>(Csr<float>::from_entries(V, V, std::move(band)));
  };
  md += "\nThe same theta-first kernels and buffers (B = 16) with a banded operator instead: row v's non-zeros are "
        "the rows v - h .. v + h, so every neighbour gather hits L1; h = 0 is the diagonal (no gathers, only the "
        "slot passes), h = 3 has the ICT graph's 7 non-zeros a row:\n\n"
        "| operator | non-zeros a row | F | fwd+bwd ms | effective GB/s | fraction of the 2-thread triad |\n"
        "|---|---|---|---|---|---|\n";
  struct BandCase {
    int64_t half, F;
  };
  for (const BandCase c : {BandCase{0, 64}, BandCase{0, 128}, BandCase{1, 128}, BandCase{3, 128}, BandCase{6, 128}}) {
    const bench::SparseTiming t = bench::time_sparse(banded(c.half), 16, c.F, true, reps);
    const std::string what = c.half == 0 ? "diagonal" : "band h = " + std::to_string(c.half);
    std::printf("cheb F %lld B 16 theta first, %s: %.3f ms, %.1f GB/s (%.0f %% of triad)\n", (long long)c.F,
                what.c_str(), 1e3 * t.seconds, t.gbs(), 100.0 * t.gbs() / triad[2]);
    md += "| " + what +
          fmt(" | %g | %g | %.3f | %.1f | %.0f %% |\n", double(2 * c.half + 1), double(c.F), 1e3 * t.seconds, t.gbs(),
              100.0 * t.gbs() / triad[2]);
  }

  // Each compare.sh case's bound from its own step's counts, at the 2-thread limits above.
  omp_set_num_threads(2);
  const bench::Limits lim{bench::fma_peak_gflops(2, reps), triad[2], 2};
  md += "\nThe roofline bound of each bench/compare.sh case (bench/README.md, \"Roofline bound\"): one step's GEMM "
        "FLOPs (ag::gemm's count) at " +
        fmt("%.1f", lim.peak_gflops) + " GFLOP/s (the FP32 FMA peak, 2 threads; GEMM 2048^3 reaches " +
        fmt("%.1f", gemm[0][2]) +
        ") + the bytes its kernels report they must move, the other ops' bytes "
        "estimated from their tensor sizes, and zero_grad + the optimiser's state traffic, at " +
        fmt("%.1f", lim.triad_gbs) +
        " GB/s (the 2-thread triad):\n\n"
        "| case | V | B | GEMM GFLOP | kernel GB | estimated GB | optimiser GB | GEMM s | memory s | bound s |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& j : bench::case_bounds(words(cases), ints(vertices), ints(batches), lim)) {
    auto d = [&](const char* k) { return j[k].get<double>(); };
    md += "| " + j["case"].get<std::string>() + " | " + std::to_string(j["V"].get<int64_t>()) + " | " +
          std::to_string(j["B"].get<int64_t>()) +
          fmt(" | %.2f | %.3f | %.3f | %.4f", d("gemm_gflop"), d("kernel_gb"), d("estimated_gb"), d("optimizer_gb")) +
          fmt(" | %.4f | %.4f | %.4f |\n", d("gemm_s"), d("memory_s"), d("bound_s"));
  }
  if (write) bench::update_results_section(std::string(MESHGRAD_SOURCE_DIR) + "/bench/RESULTS.md", "roofline", md);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_roofline: %s\n", e.what());
  return 1;
}
