// Mesh pooling: the row kernel, the tape node (forward and backward), and the float and double
// instantiations (layout and determinism: pool.hpp).
#include "layers/pool.hpp"

#include <algorithm>
#include <atomic>

#include "autograd/profile.hpp"
#include "layers/cheb_kernels.hpp"
#include "layers/vec_lanes.hpp"

namespace mg::nn {

namespace {

std::atomic<int64_t> parallel_min{kPoolParallelMin};

using detail::Lanes;
using detail::load;
using detail::store;

// N registers of features [0, N * lanes) of one output row: sum over the non-zeros k0..k1 (k0 < k1)
// of w * in[c * F + ...], in CSR order, then stored into out (or added to it). The row stays in
// registers (bench/README.md, "Pooling rows in registers").
template <int N, typename T>
inline void row_block(const Csr<T>& A, int64_t k0, int64_t k1, const T* __restrict in, int64_t F, T* __restrict out,
                      bool accumulate) {
  using V = typename Lanes<T>::vec;
  constexpr int L = Lanes<T>::n;
  V acc[N];
  {
    const T w = A.val[size_t(k0)];
    const T* s = in + int64_t(A.col[size_t(k0)]) * F;
#pragma GCC unroll 8
    for (int j = 0; j < N; ++j) acc[j] = w * load<V>(s + j * L);
  }
  for (int64_t k = k0 + 1; k < k1; ++k) {
    const T w = A.val[size_t(k)];
    const T* s = in + int64_t(A.col[size_t(k)]) * F;
#pragma GCC unroll 8
    for (int j = 0; j < N; ++j) acc[j] += w * load<V>(s + j * L);
  }
  if (accumulate) {
#pragma GCC unroll 8
    for (int j = 0; j < N; ++j) store(out + j * L, load<V>(out + j * L) + acc[j]);
  } else {
#pragma GCC unroll 8
    for (int j = 0; j < N; ++j) store(out + j * L, acc[j]);
  }
}

// The last n (< lanes) features of a row, the same sums one value at a time (F = 3: all of them).
template <typename T>
inline void row_tail(const Csr<T>& A, int64_t k0, int64_t k1, const T* __restrict in, int64_t F, T* __restrict out,
                     int64_t n, bool accumulate) {
  for (int64_t f = 0; f < n; ++f) {
    T s = A.val[size_t(k0)] * in[int64_t(A.col[size_t(k0)]) * F + f];
    for (int64_t k = k0 + 1; k < k1; ++k) s += A.val[size_t(k)] * in[int64_t(A.col[size_t(k)]) * F + f];
    out[f] = accumulate ? out[f] + s : s;
  }
}

// Output row r of mesh block `in` into `out` (F values): blocks of 4, 2, 1 registers, then the tail.
// Which code forms a value depends only on F and its column, never on the thread that runs the row.
template <typename T>
inline void row(const Csr<T>& A, int64_t r, const T* __restrict in, int64_t F, T* __restrict out, bool accumulate) {
  constexpr int64_t L = Lanes<T>::n;
  const int64_t k0 = A.row_ptr[size_t(r)], k1 = A.row_ptr[size_t(r) + 1];
  if (k0 == k1) {  // an empty row: y = 0, and nothing to add to dx
    if (!accumulate) std::fill(out, out + F, T(0));
    return;
  }
  int64_t f = 0;
  for (; f + 4 * L <= F; f += 4 * L) row_block<4>(A, k0, k1, in + f, F, out + f, accumulate);
  if (f + 2 * L <= F) {
    row_block<2>(A, k0, k1, in + f, F, out + f, accumulate);
    f += 2 * L;
  }
  if (f + L <= F) {
    row_block<1>(A, k0, k1, in + f, F, out + f, accumulate);
    f += L;
  }
  if (f < F) row_tail(A, k0, k1, in + f, F, out + f, F - f, accumulate);
}

}  // namespace

template <typename T>
PoolMatrix<T>::PoolMatrix(Csr<T> M) {
  M.validate("PoolMatrix");
  auto shared = std::make_shared<const Csr<T>>(std::move(M));
  transpose = std::make_shared<const Csr<T>>(csr_transpose(*shared));
  op = std::move(shared);
}

template <typename T>
void pool_rows(const Csr<T>& A, const T* in, T* out, int64_t B, int64_t F, bool accumulate) {
  const int64_t R = A.rows, C = A.cols, N = B * R;
  if (ag::OpProfile::counting()) {  // the roofline count (autograd/profile.hpp): what the product must move
    // Reads: the input rows the non-zeros gather (all C, or as many as there are non-zeros when
    // fewer: a down-sampling selects); writes: every output row, or, accumulating, each non-empty
    // row read and written (an empty row is not touched); the CSR once.
    int64_t touched = R;
    if (accumulate)
      for (int64_t r = 0; r < R; ++r) touched -= A.row_ptr[size_t(r)] == A.row_ptr[size_t(r) + 1];
    const double in_rows = double(std::min<int64_t>(C, A.nnz())), out_rows = double(accumulate ? 2 * touched : R);
    ag::OpProfile::add_bytes(double(B * F) * (in_rows + out_rows) * sizeof(T) +
                             double(A.nnz()) * (sizeof(int32_t) + sizeof(T)) + double(R + 1) * sizeof(int64_t));
  }
  // Each (mesh, row) pair is one iteration: at B = 16 the 2353 rows of COMA's coarsest levels
  // become 37 648, enough to split evenly over the threads.
#pragma omp parallel for schedule(static) if (N * F >= parallel_min.load(std::memory_order_relaxed))
  for (int64_t i = 0; i < N; ++i) {
    const int64_t b = i / R;
    row(A, i - b * R, in + b * C * F, F, out + i * F, accumulate);
  }
}

template <typename T>
Var<T> pool(const std::shared_ptr<const PoolMatrix<T>>& M, const Var<T>& x) {
  if (!M) throw Error("pool: no pooling matrix");
  if (!x.defined()) throw Error("pool: the input is a null Var");
  const Shape& sx = x.shape();
  const int64_t rows = M->rows(), cols = M->cols();
  if (sx.size() != 3 || sx[1] != cols)
    throw Error(msg("pool: input shape ", ag::shape_str(sx), " does not fit the pooling matrix of shape [", rows, ", ",
                    cols, "] (expected [B, ", cols, ", F])"));
  const int64_t B = sx[0], F = sx[2];
  auto y = Tensor<T>::uninit({B, rows, F});
  pool_rows(*M->op, x.value().data(), y.data(), B, F, false);
  // dx_b += M^T dy_b, a gather over M^T's rows (pool.hpp: why not a scatter over M's).
  auto backward = [M, B, F](const Tensor<T>& gy, const std::vector<Tensor<T>*>& gin) {
    if (Tensor<T>* gx = gin[0]) pool_rows(*M->transpose, gy.data(), gx->data(), B, F, true);
  };
  return ag::record<T>("pool", std::move(y), {x}, backward);
}

namespace detail {
void set_pool_parallel_min(int64_t values) {
  parallel_min.store(values > 0 ? values : kPoolParallelMin, std::memory_order_relaxed);
}
}  // namespace detail

#define MG_POOL_INSTANTIATE(T)                                                     \
  template struct PoolMatrix<T>;                                                   \
  template void pool_rows<T>(const Csr<T>&, const T*, T*, int64_t, int64_t, bool); \
  template Var<T> pool<T>(const std::shared_ptr<const PoolMatrix<T>>&, const Var<T>&);
MG_POOL_INSTANTIATE(float)
MG_POOL_INSTANTIATE(double)
#undef MG_POOL_INSTANTIATE

}  // namespace mg::nn
