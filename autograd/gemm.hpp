#pragma once
// gemm(dst, a, b, accumulate): dst (+)= a * b on Eigen maps or blocks of them, the one place the
// engine and the layers multiply dense matrices.
//
// Why not just `dst.noalias() = a * b`: Eigen's own OpenMP split is pathological for the thin
// shapes of this network (a batch of 16 through a 28227 -> 300 layer ran 25x slower on 2 threads
// than on 1), and small products pay more for starting threads than they compute. So: small work
// runs on the calling thread (gemm_serial); large work is split here into one contiguous slab of the
// larger output dimension per thread (multiples of 16 rows or columns), each thread running a
// serial GEMM on its slab; a small output from a deep inner dimension is split over the inner
// dimension instead (gemm_split_inner), the partial products added in thread order. The split
// depends only on the shapes and the thread count, so results do not depend on timing; they may
// differ between thread counts.
//
// With MESHGRAD_OPENBLAS (the default build, CMake option MESHGRAD_BLAS) the serial product on a
// slab is OpenBLAS's sgemm/dgemm, single-threaded, instead of Eigen's: the same split, a kernel
// 2-3x faster on the ChebConv products (bench/README.md, "OpenBLAS on a slab"). Called inside our
// parallel regions, OpenBLAS's OpenMP build runs on the calling thread. openblas_set_num_threads(1)
// must not be called: OpenBLAS then serialises concurrent calls.
#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "autograd/profile.hpp"

#ifdef MESHGRAD_OPENBLAS
#include <cblas.h>
#endif

namespace mg::ag {

namespace detail {
// Eigen never starts threads of its own in a meshgrad process: every product's split is decided
// by gemm() below. (Leaving Eigen's threads on and calling it inside a one-thread OpenMP region
// instead is two orders of magnitude slower on thin products: bench/README.md, "Eigen's threads".)
inline const bool eigen_single_threaded = [] {
  Eigen::setNbThreads(1);
  return true;
}();

#ifdef MESHGRAD_OPENBLAS
// An operand as BLAS sees it: a pointer, a leading dimension, and whether it is stored row-major.
// Only expressions with direct access and unit inner stride qualify (Maps, Blocks of them, their
// Transposes); anything else goes to Eigen.
template <typename X>
constexpr bool blas_operand() {
  using E = std::decay_t<X>;
  using S = typename E::Scalar;
  return (std::is_same_v<S, float> || std::is_same_v<S, double>) && (int(E::Flags) & Eigen::DirectAccessBit) &&
         !E::IsVectorAtCompileTime;
}
template <typename X>
constexpr bool row_major() {
  return int(std::decay_t<X>::Flags) & Eigen::RowMajorBit;
}
// The smallest leading dimension BLAS accepts for an operand of `rows` x `cols` in its own order.
template <typename X>
bool blas_layout_ok(const X& x) {
  const int64_t inner = row_major<X>() ? x.cols() : x.rows();
  return x.innerStride() == 1 && x.outerStride() >= std::max<int64_t>(1, inner);
}

// dst (+)= a * b by ?gemm when all three qualify (returns false otherwise). The call is in dst's
// storage order; an operand stored the other way is passed transposed.
template <typename D, typename A, typename B>
bool blas_gemm(D& dst, const A& a, const B& b, bool accumulate) {
  if constexpr (blas_operand<D>() && blas_operand<A>() && blas_operand<B>() &&
                std::is_same_v<typename std::decay_t<D>::Scalar, typename std::decay_t<A>::Scalar> &&
                std::is_same_v<typename std::decay_t<D>::Scalar, typename std::decay_t<B>::Scalar>) {
    using T = typename std::decay_t<D>::Scalar;
    if (!blas_layout_ok(dst) || !blas_layout_ok(a) || !blas_layout_ok(b)) return false;
    constexpr bool rm = row_major<D>();
    const auto order = rm ? CblasRowMajor : CblasColMajor;
    const auto ta = row_major<A>() == rm ? CblasNoTrans : CblasTrans;
    const auto tb = row_major<B>() == rm ? CblasNoTrans : CblasTrans;
    const int m = int(dst.rows()), n = int(dst.cols()), k = int(a.cols());
    // beta = 0 would have OpenBLAS clear dst in a pass of its own (sgemm_beta), at a fraction of a
    // plain fill's speed (bench/README.md, "BLAS beta"); dst is zeroed here and beta = 1 instead.
    // 0 + x is x, so the bits are BLAS's.
    if (!accumulate) dst.setZero();
    const T beta = T(1);
    if constexpr (std::is_same_v<T, float>)
      cblas_sgemm(order, ta, tb, m, n, k, 1.0f, a.data(), int(a.outerStride()), b.data(), int(b.outerStride()), beta,
                  dst.data(), int(dst.outerStride()));
    else
      cblas_dgemm(order, ta, tb, m, n, k, 1.0, a.data(), int(a.outerStride()), b.data(), int(b.outerStride()), beta,
                  dst.data(), int(dst.outerStride()));
    return true;
  } else {
    return false;
  }
}
#endif
}  // namespace detail

inline constexpr double kGemmThreadedWork = double(1 << 21);  // multiply-adds
// A thin product (one or a few batch rows through a Dense layer, or its weight gradient, an outer
// product) is a memory-bound pass over the weights: two threads stream them faster already from a
// 1 MB matrix, where a compute-bound product is still too small to split.
inline constexpr double kGemmThreadedThinWork = double(1 << 18);
inline constexpr double kGemmLazyWork = 32768;               // below: coefficient-based product

// dst (+)= a * b on the calling thread. Eigen's coefficient-based product only for tiny products:
// with a deep inner dimension or a transposed operand it is 10-40x slower than GEMM
// (bench/README.md, "Coefficient-based products"). Eigen's GEMM is serial (see above).
template <typename D, typename A, typename B>
void gemm_serial(D&& dst, const A& a, const B& b, bool accumulate) {
  const double work = double(a.rows()) * double(a.cols()) * double(b.cols());
  if (work < kGemmLazyWork) {
    if (accumulate) dst.noalias() += a.lazyProduct(b);
    else dst.noalias() = a.lazyProduct(b);
  } else {
#ifdef MESHGRAD_OPENBLAS
    if (detail::blas_gemm(dst, a, b, accumulate)) return;
#endif
    if (accumulate) dst.noalias() += a * b;
    else dst.noalias() = a * b;
  }
}

// A small output from a deep inner dimension (ChebConv's dTheta = x^T dU: 128 x 128 from the
// 150 544 rows of a 9409-vertex batch of 16): split over the output, every thread would pack and
// stream the whole of the larger operand. Instead each thread takes one slab of the inner
// dimension; thread 0 accumulates into dst, the others into private partial products, which are
// added to dst afterwards in thread order (so the sum order is fixed for a thread count).
// bench/README.md, "Inner-dimension split", has what it gains on those shapes.
inline constexpr int64_t kGemmSplitInner = 65536;

template <typename D, typename A, typename B>
void gemm_split_inner(D& dst, const A& a, const B& b, bool accumulate, int threads) {
  using T = typename std::decay_t<D>::Scalar;
  using Partial = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const int64_t R = dst.rows(), C = dst.cols(), n = a.cols();
  std::vector<Partial> partial(size_t(threads > 1 ? threads - 1 : 0));
#pragma omp parallel num_threads(threads)
  {
    const int64_t T_ = omp_get_num_threads(), t = omp_get_thread_num();
    const int64_t chunk = ((n + T_ - 1) / T_ + 15) / 16 * 16;
    const int64_t s = std::min(n, t * chunk), e = std::min(n, s + chunk);
    if (t == 0) {
      gemm_serial(dst, a.middleCols(s, e - s), b.middleRows(s, e - s), accumulate);
    } else {
      Partial& p = partial[size_t(t - 1)];
      p.resize(R, C);  // sized first: BLAS writes into dst, it cannot resize it
      if (e > s) gemm_serial(p, a.middleCols(s, e - s), b.middleRows(s, e - s), false);
      else p.setZero();
    }
#pragma omp barrier
#pragma omp for schedule(static)
    for (int64_t r = 0; r < R; ++r)
      for (int64_t q = 1; q < T_; ++q) dst.row(r) += partial[size_t(q - 1)].row(r);
  }
}

template <typename D, typename A, typename B>
void gemm(D&& dst, const A& a, const B& b, bool accumulate) {
  const int64_t R = dst.rows(), C = dst.cols();
  const double work = double(R) * double(C) * double(a.cols());
  OpProfile::add_flops(2 * work);
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  const bool thin = std::min({R, C, int64_t(a.cols())}) <= 16;
  if (threads <= 1 || work < (thin ? kGemmThreadedThinWork : kGemmThreadedWork) || std::max(R, C) < 32) {
    gemm_serial(dst, a, b, accumulate);
    return;
  }
  const int64_t inner = a.cols();
  if (inner >= kGemmSplitInner && inner >= 16 * std::max(R, C)) {
    gemm_split_inner(dst, a, b, accumulate, threads);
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
