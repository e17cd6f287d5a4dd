// The one compiled dense product (gemm.hpp): the split over threads, and on each slab the serial
// product on Eigen maps in the operands' own storage orders.
#include "autograd/gemm.hpp"

#include <omp.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "autograd/gemm_kernels.hpp"
#include "autograd/gemm_tile.hpp"
#include "autograd/profile.hpp"

#ifdef MESHGRAD_OPENBLAS
#include <cblas.h>
#endif

namespace mg::ag {

namespace {

template <typename T>
int64_t inner_size(const GemmOperand<T>& x) {
  return x.row_major ? x.cols : x.rows;
}

// Rows [s, s + n) or columns [s, s + n) of an operand: Eigen's middleRows / middleCols.
template <typename T>
GemmOperand<T> rows_of(const GemmOperand<T>& x, int64_t s, int64_t n) {
  return {n ? (x.row_major ? x.data + s * x.outer : x.data + s) : x.data, n, x.cols, x.outer, x.row_major};
}
template <typename T>
GemmOperand<T> cols_of(const GemmOperand<T>& x, int64_t s, int64_t n) {
  return {n ? (x.row_major ? x.data + s : x.data + s * x.outer) : x.data, x.rows, n, x.outer, x.row_major};
}

template <typename T, int Order>
using OperandMap = Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Order>, 0, Eigen::OuterStride<>>;
template <typename T, int Order>
using ConstOperandMap =
    Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Order>, 0, Eigen::OuterStride<>>;

// An empty operand may have a leading dimension of 0, which a map's stride must not be.
template <typename T>
Eigen::OuterStride<> stride_of(const GemmOperand<T>& x) {
  return Eigen::OuterStride<>(std::max<int64_t>({x.outer, inner_size(x), 1}));
}

#ifdef MESHGRAD_OPENBLAS
// The smallest leading dimension BLAS accepts for an operand in its own order.
template <typename T>
bool blas_layout_ok(const GemmOperand<T>& x) {
  return x.outer >= std::max<int64_t>(1, inner_size(x));
}

// dst (+)= a * b by ?gemm (returns false when an operand's layout does not qualify). The call is in
// dst's storage order; an operand stored the other way is passed transposed.
template <typename T>
bool blas_gemm(const GemmOperand<T>& d, const GemmOperand<const T>& a, const GemmOperand<const T>& b, bool accumulate) {
  if (!blas_layout_ok(d) || !blas_layout_ok(a) || !blas_layout_ok(b)) return false;
  const auto order = d.row_major ? CblasRowMajor : CblasColMajor;
  const auto ta = a.row_major == d.row_major ? CblasNoTrans : CblasTrans;
  const auto tb = b.row_major == d.row_major ? CblasNoTrans : CblasTrans;
  const int m = int(d.rows), n = int(d.cols), k = int(a.cols);
  // beta = 0 would have OpenBLAS clear dst in a pass of its own (sgemm_beta), at a fraction of a
  // plain fill's speed (bench/README.md, "BLAS beta"); dst is zeroed here and beta = 1 instead.
  // 0 + x is x, so the bits are BLAS's.
  if (!accumulate) {
    if (d.row_major) OperandMap<T, Eigen::RowMajor>(d.data, d.rows, d.cols, stride_of(d)).setZero();
    else OperandMap<T, Eigen::ColMajor>(d.data, d.rows, d.cols, stride_of(d)).setZero();
  }
  if constexpr (std::is_same_v<T, float>)
    cblas_sgemm(order, ta, tb, m, n, k, 1.0f, a.data, int(a.outer), b.data, int(b.outer), 1.0f, d.data, int(d.outer));
  else cblas_dgemm(order, ta, tb, m, n, k, 1.0, a.data, int(a.outer), b.data, int(b.outer), 1.0, d.data, int(d.outer));
  return true;
}
#endif

// Which serial FP32 product a slab gets (docs/autograd.md, "Our GEMM"): ours (gemm_kernels.hpp)
// where it is at least as fast as OpenBLAS on the slab (bench/README.md, "Our GEMM"), else BLAS
// (or Eigen). MESHGRAD_GEMM=blas in the environment keeps every product on BLAS / Eigen, so that a
// benchmark can compare the two in one binary; =ours gives ours every shape it takes.
enum class GemmChoice { Auto, Blas, Ours };
GemmChoice gemm_choice() {
  static const GemmChoice c = [] {
    const char* e = std::getenv("MESHGRAD_GEMM");
    if (e && std::strcmp(e, "blas") == 0) return GemmChoice::Blas;
    if (e && std::strcmp(e, "ours") == 0) return GemmChoice::Ours;
    return GemmChoice::Auto;
  }();
  return c;
}

// C (m x n, n < 16) (+)= A B, the narrow layers' products (64 -> 3: U = x Theta with 9 columns, and
// dTheta = x^T dU from every row of the batch), by our AVX-512 kernels: many rows of A read in place
// against B packed into one 16-column strip (rows_by_strip_sgemm), or few rows from a deep inner
// dimension as C^T = B^T A^T with A^T read in place (stream_b_sgemm). OpenBLAS packs the large
// operand first and ran these at 16-25 GB/s of it (bench/README.md, "Thin outputs"). False: the
// shape is neither, or the CPU has no AVX-512.
bool thin_output(int64_t m, int64_t n, int64_t k, const float* a, int64_t ars, int64_t acs, const float* b, int64_t brs,
                 int64_t bcs, float* c, int64_t ldc, bool accumulate) {
  if (m >= 256 && k >= 16 && acs == 1) {
    thread_local std::vector<float> strip;
    if (strip.size() < size_t(k * 16)) strip.resize(size_t(k * 16));
    detail::gemm_tile::pack_b(b, brs, bcs, k, n, 16, strip.data());
    return detail::rows_by_strip_sgemm(m, k, a, ars, strip.data(), int(n), c, ldc, accumulate);
  }
  if (m >= 48 && m <= 256 && k >= 1024 && ars == 1) {
    thread_local std::vector<float> ct;
    if (ct.size() < size_t(n * m)) ct.resize(size_t(n * m));
    if (!detail::stream_b_sgemm(n, m, k, b, bcs, brs, a, acs, ct.data(), m, false)) return false;
    detail::gemm_tile::add_transposed(ct.data(), m, m, n, c, ldc, accumulate);
    return true;
  }
  return false;
}

// dst (+)= a * b by our kernel, if it takes the shape: row-major dst of m x n with m >= 48, n >= 16
// and an inner dimension of at least 32 (a column-major dst is its transpose, B^T A^T). Thinner
// products are a pass over the weights, which packing B would only lengthen, or over C, which
// OpenBLAS streams better (a Dense layer's weight gradient from 16 batch rows; bench/README.md,
// "Our GEMM").
bool ours_gemm(const GemmOperand<float>& d, const GemmOperand<const float>& a, const GemmOperand<const float>& b,
               bool accumulate) {
  if (gemm_choice() == GemmChoice::Blas) return false;
  auto rs = [](const GemmOperand<const float>& x) { return x.row_major ? x.outer : int64_t(1); };
  auto cs = [](const GemmOperand<const float>& x) { return x.row_major ? int64_t(1) : x.outer; };
  int64_t m = d.rows, n = d.cols;
  const int64_t k = a.cols;
  const float *pa = a.data, *pb = b.data;
  int64_t ars = rs(a), acs = cs(a), brs = rs(b), bcs = cs(b);
  if (!d.row_major) {  // C^T = B^T A^T: B^T's (i, p) is B's (p, i)
    std::swap(m, n);
    std::swap(pa, pb);
    std::swap(ars, bcs);
    std::swap(acs, brs);
  }
  if (n < 16 && thin_output(m, n, k, pa, ars, acs, pb, brs, bcs, d.data, d.outer, accumulate)) return true;
  if (gemm_choice() == GemmChoice::Auto) {
    if (m < 48 || n < 16 || k < 32) return false;
  }
  return detail::packed_sgemm(m, n, k, pa, ars, acs, pb, brs, bcs, d.data, d.outer, accumulate);
}

// dst (+)= a * b on the calling thread, on maps in the three operands' storage orders. Eigen's
// coefficient-based product only for tiny products: with a deep inner dimension or a transposed
// operand it is 10-40x slower than GEMM (bench/README.md, "Coefficient-based products").
template <typename T, int DO, int AO, int BO>
void serial_in_orders(const GemmOperand<T>& d, const GemmOperand<const T>& a, const GemmOperand<const T>& b,
                      bool accumulate) {
  OperandMap<T, DO> dst(d.data, d.rows, d.cols, stride_of(d));
  const ConstOperandMap<T, AO> am(a.data, a.rows, a.cols, stride_of(a));
  const ConstOperandMap<T, BO> bm(b.data, b.rows, b.cols, stride_of(b));
  const double work = double(a.rows) * double(a.cols) * double(b.cols);
  if (work < kGemmLazyWork) {
    if (accumulate) dst.noalias() += am.lazyProduct(bm);
    else dst.noalias() = am.lazyProduct(bm);
    return;
  }
  if constexpr (std::is_same_v<T, float>) {
    if (ours_gemm(d, a, b, accumulate)) return;
  }
#ifdef MESHGRAD_OPENBLAS
  if (blas_gemm(d, a, b, accumulate)) return;
#endif
  if (accumulate) dst.noalias() += am * bm;
  else dst.noalias() = am * bm;
}

template <typename T>
void gemm_serial(const GemmOperand<T>& d, const GemmOperand<const T>& a, const GemmOperand<const T>& b,
                 bool accumulate) {
  constexpr int R = Eigen::RowMajor, C = Eigen::ColMajor;
  const int orders = (d.row_major ? 4 : 0) | (a.row_major ? 2 : 0) | (b.row_major ? 1 : 0);
  switch (orders) {
    case 7: return serial_in_orders<T, R, R, R>(d, a, b, accumulate);
    case 6: return serial_in_orders<T, R, R, C>(d, a, b, accumulate);
    case 5: return serial_in_orders<T, R, C, R>(d, a, b, accumulate);
    case 4: return serial_in_orders<T, R, C, C>(d, a, b, accumulate);
    case 3: return serial_in_orders<T, C, R, R>(d, a, b, accumulate);
    case 2: return serial_in_orders<T, C, R, C>(d, a, b, accumulate);
    case 1: return serial_in_orders<T, C, C, R>(d, a, b, accumulate);
    default: return serial_in_orders<T, C, C, C>(d, a, b, accumulate);
  }
}

// A small output from a deep inner dimension (ChebConv's dTheta = x^T dU: 128 x 128 from the
// 150 544 rows of a 9409-vertex batch of 16): split over the output, every thread would pack and
// stream the whole of the larger operand. Instead each thread takes one slab of the inner
// dimension; thread 0 accumulates into dst, the others into private partial products, which are
// added to dst afterwards in thread order (so the sum order is fixed for a thread count).
// bench/README.md, "Inner-dimension split", has what it gains on those shapes.
template <typename T>
void gemm_split_inner(const GemmOperand<T>& d, const GemmOperand<const T>& a, const GemmOperand<const T>& b,
                      bool accumulate, int threads) {
  using Partial = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const int64_t R = d.rows, C = d.cols, n = a.cols;
  std::vector<Partial> partial(size_t(threads > 1 ? threads - 1 : 0));
  OperandMap<T, Eigen::RowMajor> dst_rm(d.data, R, C, stride_of(d));
  OperandMap<T, Eigen::ColMajor> dst_cm(d.data, R, C, stride_of(d));
#pragma omp parallel num_threads(threads)
  {
    const int64_t T_ = omp_get_num_threads(), t = omp_get_thread_num();
    const int64_t chunk = ((n + T_ - 1) / T_ + 15) / 16 * 16;
    const int64_t s = std::min(n, t * chunk), e = std::min(n, s + chunk);
    if (t == 0) {
      gemm_serial(d, cols_of(a, s, e - s), rows_of(b, s, e - s), accumulate);
    } else {
      Partial& p = partial[size_t(t - 1)];
      p.resize(R, C);  // sized first: BLAS writes into dst, it cannot resize it
      if (e > s)
        gemm_serial(GemmOperand<T>{p.data(), R, C, C, true}, cols_of(a, s, e - s), rows_of(b, s, e - s), false);
      else p.setZero();
    }
#pragma omp barrier
#pragma omp for schedule(static)
    for (int64_t r = 0; r < R; ++r)
      for (int64_t q = 1; q < T_; ++q) {
        if (d.row_major) dst_rm.row(r) += partial[size_t(q - 1)].row(r);
        else dst_cm.row(r) += partial[size_t(q - 1)].row(r);
      }
  }
}

// A product of at most 4 rows of A (a batch of one through a Dense layer, and its dx) is a pass over
// the weight matrix B: BLAS packs B first, which reads it twice and writes it once (bench/README.md,
// "Rows of one"). Here B is streamed once: stored
// by rows, each thread adds a_p * B[p, block] for every p into a block of its columns held in
// cache (each element summed over p in order); stored by columns, each output is one dot product
// over B's contiguous column in 16 fixed lanes. Either way each output element is computed by one
// thread in an order that depends on nothing else, so the result is the same for every thread
// count. A's rows are first copied side by side.
inline constexpr int64_t kRowsOfOne = 4;

// B stored by columns, float, AVX-512, columns of at least 1024: the dot products by our kernel
// (gemm_kernels.hpp, rows_dot_sgemm), four columns at a time; false: the portable loop below, which
// is as fast on short columns (bench/README.md, "Rows of one").
template <typename T>
bool dot_rows_float(int64_t m, int64_t n, int64_t k, const T* a, const T* b, int64_t bld, T* c, int64_t ldc,
                    bool accumulate) {
  if constexpr (std::is_same_v<T, float>)
    return gemm_choice() != GemmChoice::Blas && k >= 1024 &&
           detail::rows_dot_sgemm(m, n, k, a, b, bld, c, ldc, accumulate);
  else return false;
}

template <typename T>
bool gemm_few_rows(const GemmOperand<T>& d, const GemmOperand<const T>& a, const GemmOperand<const T>& b,
                   bool accumulate, int threads) {
  const int64_t m = d.rows, n = d.cols, k = a.cols;
  if (!d.row_major || m > kRowsOfOne || m < 1 || n < 64 || k < 64 || double(n) * double(k) < 65536.0) return false;
  // The copies live in thread-local buffers that grow once: a training step allocates nothing here.
  thread_local std::vector<T> as;
  if (as.size() < size_t(m * k)) as.resize(size_t(m * k));
  for (int64_t r = 0; r < m; ++r)
    for (int64_t p = 0; p < k; ++p)
      as[size_t(r * k + p)] = a.row_major ? a.data[r * a.outer + p] : a.data[r + p * a.outer];
  const int nt = double(n) * double(k) * double(m) < double(kGemmThreadedThinWork) ? 1 : threads;
  const std::vector<T>& a_rows = as;
#pragma omp parallel num_threads(nt)
  {
    const int64_t T_ = omp_get_num_threads(), t = omp_get_thread_num();
    const int64_t chunk = ((n + T_ - 1) / T_ + 15) / 16 * 16;
    const int64_t j0 = std::min(n, t * chunk), j1 = std::min(n, j0 + chunk);
    if (b.row_major) {
      constexpr int64_t kBlock = 4096;  // columns of acc: 4 rows x 16 KB stay in L1/L2 while B streams
      thread_local std::vector<T> acc;
      if (acc.size() < size_t(m * kBlock)) acc.resize(size_t(m * kBlock));
      for (int64_t c0 = j0; c0 < j1; c0 += kBlock) {
        const int64_t w = std::min(kBlock, j1 - c0);
        for (int64_t r = 0; r < m; ++r) {
          T* ar = acc.data() + r * kBlock;
          const T* cr = d.data + r * d.outer + c0;
          for (int64_t j = 0; j < w; ++j) ar[j] = accumulate ? cr[j] : T(0);
        }
        for (int64_t p = 0; p < k; ++p) {
          const T* bp = b.data + p * b.outer + c0;
          for (int64_t r = 0; r < m; ++r) {
            const T ap = a_rows[size_t(r * k + p)];
            T* __restrict ar = acc.data() + r * kBlock;
#pragma omp simd
            for (int64_t j = 0; j < w; ++j) ar[j] += ap * bp[j];
          }
        }
        for (int64_t r = 0; r < m; ++r)
          std::copy(acc.data() + r * kBlock, acc.data() + r * kBlock + w, d.data + r * d.outer + c0);
      }
    } else if (!dot_rows_float(m, j1 - j0, k, a_rows.data(), b.data + j0 * b.outer, b.outer, d.data + j0, d.outer,
                               accumulate)) {
      constexpr int64_t L = 16;
      for (int64_t j = j0; j < j1; ++j) {
        const T* bj = b.data + j * b.outer;  // column j of B, contiguous over p
        for (int64_t r = 0; r < m; ++r) {
          const T* ar = a_rows.data() + r * k;
          T lane[L] = {};
          int64_t p = 0;
          for (; p + L <= k; p += L)
#pragma GCC unroll 16
            for (int64_t i = 0; i < L; ++i) lane[i] += ar[p + i] * bj[p + i];
          T sum = 0;
          for (int64_t i = 0; i < L; ++i) sum += lane[i];
          for (; p < k; ++p) sum += ar[p] * bj[p];
          T& out = d.data[r * d.outer + j];
          out = accumulate ? out + sum : sum;
        }
      }
    }
  }
  return true;
}

// A small batch (at most 16 rows of A) through a large Dense layer, by our AVX-512 kernels: the
// forward's B (the weights, row-major) is streamed in place by column slabs, one per thread
// (gemm_kernels.hpp, stream_b_sgemm); the dx form, B the transposed weights, is computed as
// C^T = W A^T, the weights' rows read in place against A^T packed once into a 16-column strip
// (rows_by_strip_sgemm), each thread a slab of W's rows. OpenBLAS packs the weights first and
// streamed them at about 20 GB/s (bench/README.md, "A small batch's Dense layers"). Each output
// element is computed by one thread in an order that depends only on the shapes: the same bits
// for every thread count. Batches of at most 4 rows keep gemm_few_rows for the dx form (as fast
// there, with no strip to pack).
bool gemm_small_batch(const GemmOperand<float>& d, const GemmOperand<const float>& a, const GemmOperand<const float>& b,
                      bool accumulate, int threads) {
  const int64_t m = d.rows, n = d.cols, k = a.cols;
  if (gemm_choice() == GemmChoice::Blas || std::strcmp(detail::packed_sgemm_isa(), "avx512") != 0) return false;
  if (!d.row_major || m < 1 || m > 16 || n < 48 || k < 32 || double(n) * double(k) < 65536.0) return false;
  if (!b.row_major && m <= kRowsOfOne) return false;
  const int64_t ars = a.row_major ? a.outer : 1, acs = a.row_major ? 1 : a.outer;
  const int nt = double(n) * double(k) * double(m) < double(kGemmThreadedThinWork) ? 1 : threads;
  if (b.row_major) {
#pragma omp parallel num_threads(nt)
    {
      const int64_t T_ = omp_get_num_threads(), t = omp_get_thread_num();
      const int64_t chunk = ((n + T_ - 1) / T_ + 15) / 16 * 16;
      const int64_t j0 = std::min(n, t * chunk), j1 = std::min(n, j0 + chunk);
      if (j1 > j0)
        detail::stream_b_sgemm(m, j1 - j0, k, a.data, ars, acs, b.data + j0, b.outer, d.data + j0, d.outer, accumulate);
    }
    return true;
  }
  thread_local std::vector<float> strip, ct;  // A^T (k x 16) and C^T (n x 16), grown once
  if (strip.size() < size_t(k * 16)) strip.resize(size_t(k * 16));
  if (ct.size() < size_t(n * 16)) ct.resize(size_t(n * 16));
  float* sp = strip.data();
  float* cp = ct.data();
#pragma omp parallel num_threads(nt)
  {
    const int64_t T_ = omp_get_num_threads(), t = omp_get_thread_num();
    const int64_t pchunk = (k + T_ - 1) / T_, p0 = std::min(k, t * pchunk), p1 = std::min(k, p0 + pchunk);
    if (p1 > p0) detail::gemm_tile::pack_b(a.data + p0 * acs, acs, ars, p1 - p0, m, 16, sp + p0 * 16);  // A^T
#pragma omp barrier
    const int64_t chunk = ((n + T_ - 1) / T_ + 11) / 12 * 12;
    const int64_t j0 = std::min(n, t * chunk), j1 = std::min(n, j0 + chunk);
    if (j1 > j0) {
      detail::rows_by_strip_sgemm(j1 - j0, k, b.data + j0 * b.outer, b.outer, sp, int(m), cp + j0 * 16, 16, false);
      detail::gemm_tile::add_transposed(cp + j0 * 16, 16, m, j1 - j0, d.data + j0, d.outer, accumulate);
    }
  }
  return true;
}

}  // namespace

// Small work runs on the calling thread; large work is split into one contiguous slab of the
// larger output dimension per thread (multiples of 16 rows or columns), each thread running a
// serial GEMM on its slab; a small output from a deep inner dimension is split over the inner
// dimension instead. The split depends only on the shapes and the thread count, so results do not
// depend on timing; they may differ between thread counts.
template <typename T>
void gemm_operands(const GemmOperand<T>& d, const GemmOperand<const T>& a, const GemmOperand<const T>& b,
                   bool accumulate) {
  const int64_t R = d.rows, C = d.cols;
  const double work = double(R) * double(C) * double(a.cols);
  OpProfile::add_flops(2 * work);
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  if constexpr (std::is_same_v<T, float>) {
    if (gemm_small_batch(d, a, b, accumulate, threads)) return;
  }
  if (gemm_few_rows(d, a, b, accumulate, threads)) return;
  const bool thin = std::min({R, C, a.cols}) <= 16;
  if (threads <= 1 || work < (thin ? kGemmThreadedThinWork : kGemmThreadedWork) || std::max(R, C) < 32) {
    gemm_serial(d, a, b, accumulate);
    return;
  }
  const int64_t inner = a.cols;
  if (inner >= kGemmSplitInner && inner >= 16 * std::max(R, C)) {
    gemm_split_inner(d, a, b, accumulate, threads);
    return;
  }
  const bool by_rows = R >= C;
  const int64_t n = by_rows ? R : C;
#pragma omp parallel num_threads(threads)
  {
    const int64_t T_ = omp_get_num_threads(), t = omp_get_thread_num();
    const int64_t chunk = ((n + T_ - 1) / T_ + 15) / 16 * 16;
    const int64_t s = std::min(n, t * chunk), e = std::min(n, s + chunk);
    if (e > s) {
      if (by_rows) gemm_serial(rows_of(d, s, e - s), rows_of(a, s, e - s), b, accumulate);
      else gemm_serial(cols_of(d, s, e - s), a, cols_of(b, s, e - s), accumulate);
    }
  }
}

template void gemm_operands<float>(const GemmOperand<float>&, const GemmOperand<const float>&,
                                   const GemmOperand<const float>&, bool);
template void gemm_operands<double>(const GemmOperand<double>&, const GemmOperand<const double>&,
                                    const GemmOperand<const double>&, bool);

}  // namespace mg::ag
