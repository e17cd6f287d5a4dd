// The machine's FP32 FMA peak: the roofline bound's GEMM term divides by it (issue 38's definition;
// bench/README.md, "Roofline bound"). Twelve independent accumulator chains a thread, each a vector
// of the widest width the CPU runs (zmm with AVX-512F, else ymm with AVX2 + FMA, chosen at run time,
// so a default-flags build measures the wide units too); flops = 2 x lanes a fused multiply-add.
#pragma once

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <chrono>

namespace mg::bench {
namespace fma_detail {

// One thread's chains: `iters` rounds of 12 fused multiply-adds on independent accumulators (explicit
// intrinsics: an ISO-mode build does not contract a * b + c). The sum is returned so nothing is dropped.
#define MG_FMA_LOOP(V, set1, fmadd, store, Lanes)                      \
  V acc[12];                                                           \
  const V a = set1(0.9999999f), b = set1(1e-7f);                       \
  for (int k = 0; k < 12; ++k) acc[k] = set1(1.0f + 1e-3f * float(k)); \
  for (long i = 0; i < iters; ++i)                                     \
    for (int k = 0; k < 12; ++k) acc[k] = fmadd(acc[k], a, b);         \
  float s = 0, lane[Lanes];                                            \
  for (int k = 0; k < 12; ++k) {                                       \
    store(lane, acc[k]);                                               \
    for (int l = 0; l < Lanes; ++l) s += lane[l];                      \
  }                                                                    \
  return s;

__attribute__((target("avx512f"), noinline)) inline float chains_zmm(long iters) {
  MG_FMA_LOOP(__m512, _mm512_set1_ps, _mm512_fmadd_ps, _mm512_storeu_ps, 16)
}
__attribute__((target("avx2,fma"), noinline)) inline float chains_ymm(long iters) {
  MG_FMA_LOOP(__m256, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_storeu_ps, 8)
}
#undef MG_FMA_LOOP

}  // namespace fma_detail

// GFLOP/s of the FMA chains on `threads` threads (best of `reps` runs of about 0.2 s each).
inline double fma_peak_gflops(int threads, int reps = 3) {
  __builtin_cpu_init();
  const bool zmm = __builtin_cpu_supports("avx512f");
  const int lanes = zmm ? 16 : 8;
  auto run = [&](long iters) {
    const auto t0 = std::chrono::steady_clock::now();
    float sink = 0;
#pragma omp parallel num_threads(threads) reduction(+ : sink)
    sink += zmm ? fma_detail::chains_zmm(iters) : fma_detail::chains_ymm(iters);
    volatile float keep = sink;
    (void)keep;
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  long iters = 1 << 16;
  const double t = run(iters);
  iters = std::max(1L, long(double(iters) * 0.2 / std::max(t, 1e-6)));
  double best = 1e300;
  for (int r = 0; r < reps; ++r) best = std::min(best, run(iters));
  return double(threads) * double(iters) * 12.0 * lanes * 2.0 / best / 1e9;
}

}  // namespace mg::bench
