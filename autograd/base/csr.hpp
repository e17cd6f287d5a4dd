#pragma once
// Compressed sparse rows: the one sparse type of meshgrad. mesh/ builds graph operators in it
// (adjacency, scaled Laplacian), layers/ runs the Chebyshev kernels over it.
#include <cstdint>
#include <vector>

#include "autograd/base/error.hpp"

namespace mg {

template <typename T>
struct Csr {
  int64_t rows = 0, cols = 0;
  std::vector<int64_t> row_ptr;  // rows + 1 offsets into col / val
  std::vector<int32_t> col;      // column of each non-zero, ascending within a row
  std::vector<T> val;            // value of each non-zero

  int64_t nnz() const { return int64_t(col.size()); }

  template <typename U>
  Csr<U> cast() const {
    Csr<U> out;
    out.rows = rows;
    out.cols = cols;
    out.row_ptr = row_ptr;
    out.col = col;
    out.val.assign(val.begin(), val.end());
    return out;
  }

  // Throws when the arrays do not describe a valid matrix (sizes, offsets, column range, order).
  void validate(const char* what = "csr") const {
    if (int64_t(row_ptr.size()) != rows + 1 || row_ptr.front() != 0 || row_ptr.back() != nnz() ||
        val.size() != col.size())
      throw Error(msg(what, ": inconsistent CSR arrays (rows ", rows, ", row_ptr ", row_ptr.size(), ", nnz ",
                      nnz(), ", values ", val.size(), ")"));
    for (int64_t r = 0; r < rows; ++r) {
      if (row_ptr[r] > row_ptr[r + 1]) throw Error(msg(what, ": row_ptr decreases at row ", r));
      for (int64_t k = row_ptr[r]; k < row_ptr[r + 1]; ++k) {
        if (col[k] < 0 || col[k] >= cols) throw Error(msg(what, ": column ", col[k], " out of range at row ", r));
        if (k > row_ptr[r] && col[k] <= col[k - 1]) throw Error(msg(what, ": columns not ascending at row ", r));
      }
    }
  }
};

}  // namespace mg
