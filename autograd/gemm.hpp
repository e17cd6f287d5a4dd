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
//
// The product itself is compiled once, in autograd/gemm.cpp, for float and double: gemm() here only
// describes each operand as a pointer, a shape, a leading dimension and a storage order (a
// GemmOperand) and calls it. Instantiating Eigen's GEMM for each expression type that reaches it
// is the heaviest part of compiling a file that multiplies (bench/README.md, "Build time"), so it
// happens in one file. Eigen's own product reduces its operands to the same description (pointer,
// stride, storage order), so the results are those of a product on the original expressions, bit
// for bit (tests/autograd/gemm_test.cpp, and bench_step --check).
#include <Eigen/Core>
#include <cstdint>
#include <type_traits>

namespace mg::ag {

namespace detail {
// Eigen never starts threads of its own in a meshgrad process: every product's split is decided
// by gemm_operands (gemm.cpp). (Leaving Eigen's threads on and calling it inside a one-thread
// OpenMP region instead is two orders of magnitude slower on thin products: bench/README.md,
// "Eigen's threads".)
inline const bool eigen_single_threaded = [] {
  Eigen::setNbThreads(1);
  return true;
}();
}  // namespace detail

inline constexpr double kGemmThreadedWork = double(1 << 21);  // multiply-adds
// A thin product (one or a few batch rows through a Dense layer, or its weight gradient, an outer
// product) is a memory-bound pass over the weights: two threads stream them faster already from a
// 1 MB matrix, where a compute-bound product is still too small to split.
inline constexpr double kGemmThreadedThinWork = double(1 << 18);
inline constexpr double kGemmLazyWork = 32768;  // below: coefficient-based product
// A small output from a deep inner dimension is split over the inner dimension (gemm.cpp): from
// 8192 rows, so that a ChebConv's dTheta over one 9409-vertex mesh (the layer sums it a group of
// meshes at a time) is split too (bench/README.md, "dTheta a group at a time").
inline constexpr int64_t kGemmSplitInner = 8192;

// A dense matrix operand as the compiled product sees it: element (i, j) is at
// data[i * outer + j] when row_major, else data[i + j * outer]. Inner stride 1.
template <typename T>
struct GemmOperand {
  T* data;
  int64_t rows, cols, outer;
  bool row_major;
};

// dst (+)= a * b on described operands; defined in gemm.cpp for float and double.
template <typename T>
void gemm_operands(const GemmOperand<T>& dst, const GemmOperand<const T>& a, const GemmOperand<const T>& b,
                   bool accumulate);
extern template void gemm_operands<float>(const GemmOperand<float>&, const GemmOperand<const float>&,
                                          const GemmOperand<const float>&, bool);
extern template void gemm_operands<double>(const GemmOperand<double>&, const GemmOperand<const double>&,
                                           const GemmOperand<const double>&, bool);

namespace detail {
// Expressions with direct access to their storage (Maps, Blocks of them, their Transposes, plain
// matrices) are described as they are; anything else is evaluated into a matrix first.
template <typename X>
constexpr bool direct_operand() {
  return int(std::decay_t<X>::Flags) & Eigen::DirectAccessBit;
}

template <typename P, typename X>
GemmOperand<P> describe(X& x) {
  constexpr bool rm = int(std::decay_t<X>::Flags) & Eigen::RowMajorBit;
  return {const_cast<P*>(x.data()), int64_t(x.rows()), int64_t(x.cols()), int64_t(x.outerStride()), rm};
}

template <typename S>
using PlainMatrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The operand as a GemmOperand over its own storage, or over `keep` holding its evaluation.
template <typename S, typename X>
GemmOperand<const S> operand(const X& x, PlainMatrix<S>& keep) {
  if constexpr (direct_operand<X>()) {
    if (x.innerStride() == 1) return describe<const S>(x);
  }
  keep = x;
  return describe<const S>(keep);
}
}  // namespace detail

// dst (+)= a * b on Eigen maps or blocks of them (any storage order), the one place the engine and
// the layers multiply dense matrices.
template <typename D, typename A, typename B>
void gemm(D&& dst, const A& a, const B& b, bool accumulate) {
  using S = typename std::decay_t<D>::Scalar;
  static_assert(std::is_same_v<S, float> || std::is_same_v<S, double>, "ag::gemm multiplies float or double");
  detail::PlainMatrix<S> keep_a, keep_b;
  const GemmOperand<const S> ga = detail::operand<S>(a, keep_a), gb = detail::operand<S>(b, keep_b);
  if constexpr (detail::direct_operand<D>()) {
    if (dst.innerStride() == 1) {
      gemm_operands<S>(detail::describe<S>(dst), ga, gb, accumulate);
      return;
    }
  }
  detail::PlainMatrix<S> out(dst.rows(), dst.cols());
  if (accumulate) out = dst;
  gemm_operands<S>(detail::describe<S>(out), ga, gb, accumulate);
  dst = out;
}

}  // namespace mg::ag
