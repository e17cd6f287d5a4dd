#pragma once
// gemm(dst, a, b, accumulate): dst (+)= a * b on Eigen maps or blocks of them, the one place the
// engine and the layers multiply dense matrices.
//
// Why not just `dst.noalias() = a * b`: Eigen's own OpenMP split is pathological for the thin
// shapes of this network (a batch of 16 through a 28227 -> 300 layer ran 25x slower on 2 threads
// than on 1), and small products pay more for starting threads than they compute. So: small work
// runs on the calling thread (gemm_serial); large work is split here into one contiguous slab of the
// larger output dimension per thread (multiples of 16 rows or columns), and each thread runs
// Eigen's serial GEMM on its slab. Every output element is computed by one thread with one
// blocking, so results do not depend on timing; they may differ between thread counts.
#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>

#include "autograd/profile.hpp"

namespace mg::ag {

namespace detail {
// Eigen never starts threads of its own in a meshgrad process: every product's split is decided
// by gemm() below. (Running Eigen's GEMM inside a one-thread OpenMP region instead made a
// 192 x 3 product with an inner dimension of 1000 take 11 ms instead of 0.09 ms.)
inline const bool eigen_single_threaded = [] {
  Eigen::setNbThreads(1);
  return true;
}();
}  // namespace detail

inline constexpr double kGemmThreadedWork = double(1 << 21);  // multiply-adds
inline constexpr double kGemmLazyWork = 32768;               // below: coefficient-based product

// dst (+)= a * b on the calling thread. Eigen's coefficient-based product only for tiny products:
// with a deep inner dimension or a transposed operand it is 10-40x slower than GEMM (ChebConv's
// dTheta, 27 x 128 from an inner dimension of 1000: 5 ms instead of 0.12 ms; G * Theta^T with an
// inner dimension of 3: 6.4 ms instead of 0.56 ms). Eigen's GEMM is serial (see above).
template <typename D, typename A, typename B>
void gemm_serial(D&& dst, const A& a, const B& b, bool accumulate) {
  const double work = double(a.rows()) * double(a.cols()) * double(b.cols());
  if (work < kGemmLazyWork) {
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
  OpProfile::add_flops(2 * work);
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
