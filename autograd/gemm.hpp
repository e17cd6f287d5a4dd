#pragma once
// gemm(dst, a, b, accumulate): dst (+)= a * b on Eigen maps or blocks of them, the one place the
// engine and the layers multiply dense matrices.
//
// Why not just `dst.noalias() = a * b`: Eigen's own OpenMP split is pathological for the thin
// shapes of this network (a batch of 16 through a 28227 -> 300 layer ran 25x slower on 2 threads
// than on 1), and small products pay more for starting threads than they compute. So: small work
// is a serial coefficient product; large work is split here into one contiguous slab of the
// larger output dimension per thread (multiples of 16 rows or columns), and each thread runs
// Eigen's serial GEMM on its slab. Every output element is computed by one thread with one
// blocking, so results do not depend on timing; they may differ between thread counts.
#include <omp.h>

#include <algorithm>
#include <cstdint>

namespace mg::ag {

inline constexpr double kGemmThreadedWork = double(1 << 21);  // multiply-adds

template <typename D, typename A, typename B>
void gemm_serial(D&& dst, const A& a, const B& b, bool accumulate) {
  if (double(a.rows()) * double(a.cols()) * double(b.cols()) < kGemmThreadedWork) {
    if (accumulate) dst.noalias() += a.lazyProduct(b);
    else dst.noalias() = a.lazyProduct(b);
  } else {
    if (accumulate) dst.noalias() += a * b;
    else dst.noalias() = a * b;
  }
}

template <typename D, typename A, typename B>
void gemm(D&& dst, const A& a, const B& b, bool accumulate) {
  const int64_t R = dst.rows(), C = dst.cols();
  const double work = double(R) * double(C) * double(a.cols());
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  if (threads <= 1 || work < kGemmThreadedWork || std::max(R, C) < 32) {
    gemm_serial(dst, a, b, accumulate);
    return;
  }
  const bool by_rows = R >= C;
  const int64_t n = by_rows ? R : C;
#pragma omp parallel num_threads(threads)
  {
    const int64_t T = omp_get_num_threads(), t = omp_get_thread_num();
    const int64_t chunk = ((n + T - 1) / T + 15) / 16 * 16;
    const int64_t s = std::min(n, t * chunk), e = std::min(n, s + chunk);
    if (e > s) {
      if (by_rows)
        gemm_serial(dst.middleRows(s, e - s), a.middleRows(s, e - s), b, accumulate);
      else
        gemm_serial(dst.middleCols(s, e - s), a, b.middleCols(s, e - s), accumulate);
    }
  }
}

}  // namespace mg::ag
