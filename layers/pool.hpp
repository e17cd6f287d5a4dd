#pragma once
// Mesh pooling (COMA, Ranjan et al. 2018): a fixed sparse matrix M down- or up-samples the vertex
// features of every mesh of a batch, y_b = M x_b.
//
//   M   [rows, cols]    CSR (a down-sampling matrix picks or averages vertices, an up-sampling one
//                       interpolates barycentrically: a few non-zeros per row)
//   x   [B, cols, F]
//   y   [B, rows, F]
//
// One tape node per call. Forward: each output row (b, r) sums M's row r times the rows of x_b in
// CSR order. Backward: dx_b += M^T dy_b, formed with the rows of M's explicit transpose (a gather:
// each row of dx_b is summed by one thread in CSR order, then added), so there is no scatter, no
// atomic and no cross-thread reduction, and the gradient has the same bits for any thread count.
// OpenMP over the B * rows output rows with a static schedule; below kPoolParallelMin output
// values the kernel runs on one thread (an OpenMP region costs more than a tiny product). Both
// paths compute every row with the same code, so the results do not depend on the path.
#include <cstdint>
#include <memory>

#include "autograd/base/csr.hpp"
#include "autograd/tape.hpp"

namespace mg::nn {

using ag::Shape;
using ag::Tensor;
using ag::Var;

// Below this many output values (B * rows * F) the kernels run serially (the same threshold as
// the Chebyshev kernels': kChebParallelMin in cheb_kernels.hpp).
inline constexpr int64_t kPoolParallelMin = 16384;

// A fixed sparse matrix and its explicit transpose, checked once (validate(): offsets, column
// range, ascending columns) when it is made, not on every call.
template <typename T>
struct PoolMatrix {
  std::shared_ptr<const Csr<T>> op;         // M, rows x cols
  std::shared_ptr<const Csr<T>> transpose;  // M^T, cols x rows (its rows drive the backward gather)

  explicit PoolMatrix(Csr<T> M);
  int64_t rows() const { return op->rows; }
  int64_t cols() const { return op->cols; }
};

// For every mesh b and output row r:  out[b][r][:] (=, or += when accumulate) sum over the
// non-zeros (c, w) of A's row r, in CSR order from zero, of w * in[b][c][:].
// in is [B][A.cols][F], out is [B][A.rows][F]; they must not overlap.
template <typename T>
void pool_rows(const Csr<T>& A, const T* in, T* out, int64_t B, int64_t F, bool accumulate);

// x [B, cols, F] -> [B, rows, F]. Throws mg::Error naming both shapes when x does not fit M.
template <typename T>
Var<T> pool(const std::shared_ptr<const PoolMatrix<T>>& M, const Var<T>& x);

extern template struct PoolMatrix<float>;
extern template struct PoolMatrix<double>;
extern template void pool_rows<float>(const Csr<float>&, const float*, float*, int64_t, int64_t, bool);
extern template void pool_rows<double>(const Csr<double>&, const double*, double*, int64_t, int64_t, bool);
extern template Var<float> pool<float>(const std::shared_ptr<const PoolMatrix<float>>&, const Var<float>&);
extern template Var<double> pool<double>(const std::shared_ptr<const PoolMatrix<double>>&, const Var<double>&);

// The module: holds the shared matrix (several layers and the decoder's mirror may share one).
template <typename T>
class Pool {
 public:
  Pool() = default;
  explicit Pool(std::shared_ptr<const PoolMatrix<T>> M) : M_(std::move(M)) {
    if (!M_) throw Error("Pool: no pooling matrix");
  }

  // x [B, cols, F] -> [B, rows, F]
  Var<T> operator()(const Var<T>& x) const { return pool(M_, x); }

  int64_t rows() const { return M_ ? M_->rows() : 0; }
  int64_t cols() const { return M_ ? M_->cols() : 0; }
  const std::shared_ptr<const PoolMatrix<T>>& matrix() const { return M_; }

 private:
  std::shared_ptr<const PoolMatrix<T>> M_;
};

namespace detail {
// For tests: the serial threshold in output values (<= 0 restores kPoolParallelMin), so that the
// same problem can run through both paths. Not for concurrent use with the kernels.
void set_pool_parallel_min(int64_t values);
}  // namespace detail

}  // namespace mg::nn
