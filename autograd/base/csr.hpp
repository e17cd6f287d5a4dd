#pragma once
// Compressed sparse rows: the operator the Chebyshev kernels (layers/cheb_kernels.hpp) sweep, and
// the form mesh/graph.hpp gives the graph operators in (adjacency, normalised and scaled Laplacian).
// Geometry that is solved rather than swept (cotangent Laplacians, deformation transfer) uses
// Eigen's sparse matrices instead. Every Csr is built by Csr::from_entries, so the invariants that
// validate() checks (ascending columns, consistent offsets) have one place that makes them.
#include <algorithm>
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

  // One stored value: (row, col) = val.
  struct Entry {
    int64_t row;
    int32_t col;
    T val;
  };

  // The rows x cols matrix of `entries`, in any order; entries at the same (row, col) are summed in
  // the order given (as Eigen's setFromTriplets does), zeros are stored. Throws on an entry out of range.
  static Csr from_entries(int64_t rows, int64_t cols, std::vector<Entry> entries, const char* what = "csr") {
    for (const Entry& e : entries)
      if (e.row < 0 || e.row >= rows || e.col < 0 || e.col >= cols)
        throw Error(msg(what, ": entry (", e.row, ", ", e.col, ") outside ", rows, " x ", cols));
    std::stable_sort(entries.begin(), entries.end(),
                     [](const Entry& a, const Entry& b) { return a.row != b.row ? a.row < b.row : a.col < b.col; });
    Csr m;
    m.rows = rows;
    m.cols = cols;
    m.row_ptr.assign(size_t(rows) + 1, 0);
    m.col.reserve(entries.size());
    m.val.reserve(entries.size());
    for (size_t k = 0; k < entries.size(); ++k) {
      const Entry& e = entries[k];
      if (k > 0 && e.row == entries[k - 1].row && e.col == entries[k - 1].col) {
        m.val.back() += e.val;
        continue;
      }
      m.col.push_back(e.col);
      m.val.push_back(e.val);
      ++m.row_ptr[size_t(e.row) + 1];
    }
    for (int64_t r = 0; r < rows; ++r) m.row_ptr[size_t(r) + 1] += m.row_ptr[size_t(r)];
    return m;
  }

  int64_t nnz() const { return int64_t(col.size()); }

  // The stored entries, row by row (from_entries of them gives back this matrix).
  std::vector<Entry> entries() const {
    std::vector<Entry> out;
    out.reserve(col.size());
    for (int64_t r = 0; r < rows; ++r)
      for (int64_t k = row_ptr[size_t(r)]; k < row_ptr[size_t(r) + 1]; ++k)
        out.push_back({r, col[size_t(k)], val[size_t(k)]});
    return out;
  }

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
      throw Error(msg(what, ": inconsistent CSR arrays (rows ", rows, ", row_ptr ", row_ptr.size(), ", nnz ", nnz(),
                      ", values ", val.size(), ")"));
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
