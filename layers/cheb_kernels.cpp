// The Chebyshev CSR kernels (layout and determinism: cheb_kernels.hpp, docs/layers.md).
#include "layers/cheb_kernels.hpp"

#include <algorithm>
#include <vector>

namespace mg::nn {

template <typename T>
Csr<T> csr_transpose(const Csr<T>& A) {
  Csr<T> t;
  t.rows = A.cols;
  t.cols = A.rows;
  t.row_ptr.assign(size_t(A.cols + 1), 0);
  for (int32_t c : A.col) ++t.row_ptr[size_t(c) + 1];
  for (int64_t r = 0; r < A.cols; ++r) t.row_ptr[size_t(r + 1)] += t.row_ptr[size_t(r)];
  t.col.resize(A.col.size());
  t.val.resize(A.val.size());
  std::vector<int64_t> next(t.row_ptr.begin(), t.row_ptr.end() - 1);
  // Rows of A in ascending order -> columns of each transposed row come out ascending.
  for (int64_t r = 0; r < A.rows; ++r)
    for (int64_t k = A.row_ptr[size_t(r)]; k < A.row_ptr[size_t(r + 1)]; ++k) {
      int64_t dst = next[size_t(A.col[size_t(k)])]++;
      t.col[size_t(dst)] = int32_t(r);
      t.val[size_t(dst)] = A.val[size_t(k)];
    }
  return t;
}

template <typename T>
bool csr_is_symmetric(const Csr<T>& A) {
  if (A.rows != A.cols) return false;
  Csr<T> t = csr_transpose(A);
  return t.row_ptr == A.row_ptr && t.col == A.col && t.val == A.val;
}

template <typename T>
ChebGraph<T>::ChebGraph(Csr<T> L) {
  L.validate("ChebGraph: scaled Laplacian");
  if (L.rows != L.cols) throw Error(msg("ChebGraph: scaled Laplacian must be square, got ", L.rows, " x ", L.cols));
  symmetric = csr_is_symmetric(L);
  auto shared = std::make_shared<const Csr<T>>(std::move(L));
  op = shared;
  transpose = symmetric ? shared : std::make_shared<const Csr<T>>(csr_transpose(*shared));
}

namespace {

// acc[b*F + f] = sum over the non-zeros (j, w) of row v, in CSR order, of w * src[j][b][f].
// This is the only place a sum is formed, so its order is the CSR order on every thread count.
template <typename T>
inline void row_product(const Csr<T>& L, int64_t v, const T* __restrict src, T* __restrict acc,
                        const ChebLayout& lay) {
  const int64_t B = lay.batch, F = lay.width;
  const int64_t begin = L.row_ptr[size_t(v)], end = L.row_ptr[size_t(v + 1)];
  std::fill(acc, acc + B * F, T(0));
  for (int64_t k = begin; k < end; ++k) {
    const T w = L.val[size_t(k)];
    const T* __restrict row = src + int64_t(L.col[size_t(k)]) * lay.row_stride;
    for (int64_t b = 0; b < B; ++b) {
      const T* __restrict s = row + b * lay.run_stride;
      T* __restrict a = acc + b * F;
#pragma omp simd
      for (int64_t f = 0; f < F; ++f) a[f] += w * s[f];
    }
  }
}

// Every row v (OpenMP, static partition) forms its products once, then `emit(off, acc)` writes
// mesh b's F sums, off being where row v of mesh b lives in the buffers of `lay`.
template <typename T, typename Emit>
void sweep_rows(const Csr<T>& L, const T* in, const ChebLayout& lay, Emit emit) {
  const int64_t V = L.rows, B = lay.batch, F = lay.width;
#pragma omp parallel if (V * B * F >= kChebParallelMin)
  {
    std::vector<T> acc(size_t(B * F));
    const Emit e = emit;  // a private copy per thread: its captures are read every row
#pragma omp for schedule(static)
    for (int64_t v = 0; v < V; ++v) {
      row_product(L, v, in, acc.data(), lay);
      for (int64_t b = 0; b < B; ++b) e(v * lay.row_stride + b * lay.run_stride, acc.data() + b * F);
    }
  }
}

}  // namespace

template <typename T>
void cheb_clenshaw_step(const Csr<T>& L, const T* in, const T* add, const T* sub, T* out, T a, const ChebLayout& lay) {
  const int64_t F = lay.width;
  sweep_rows(L, in, lay, [=](int64_t off, const T* __restrict ac) {
    T* o = out + off;  // may alias add: element f is read, then written
    const T* ad = add ? add + off : nullptr;
    const T* __restrict sb = sub ? sub + off : nullptr;
    if (ad && sb) {
#pragma omp simd
      for (int64_t f = 0; f < F; ++f) o[f] = a * ac[f] + ad[f] - sb[f];
    } else if (ad) {
#pragma omp simd
      for (int64_t f = 0; f < F; ++f) o[f] = a * ac[f] + ad[f];
    } else if (sb) {
#pragma omp simd
      for (int64_t f = 0; f < F; ++f) o[f] = a * ac[f] - sb[f];
    } else {
#pragma omp simd
      for (int64_t f = 0; f < F; ++f) o[f] = a * ac[f];
    }
  });
}

template <typename T>
void cheb_forward_step(const Csr<T>& L, const T* in, const T* prev, T* out, T a, const ChebLayout& lay) {
  cheb_clenshaw_step(L, in, static_cast<const T*>(nullptr), prev, out, a, lay);
}

template <typename T>
void cheb_backward_step(const Csr<T>& Lt, const T* g_k, T* g_lower, T* g_lower2, T a, const ChebLayout& lay) {
  const int64_t F = lay.width;
  sweep_rows(Lt, g_k, lay, [=](int64_t off, const T* __restrict ac) {
    T* __restrict lo = g_lower + off;
#pragma omp simd
    for (int64_t f = 0; f < F; ++f) lo[f] += a * ac[f];
    if (g_lower2) {
      // Row v of g_k is only read here and by neighbours' gathers, never written: no race.
      T* __restrict lo2 = g_lower2 + off;
      const T* __restrict gk = g_k + off;
#pragma omp simd
      for (int64_t f = 0; f < F; ++f) lo2[f] -= gk[f];
    }
  });
}

// The meshes of a batch go through the recurrence a few at a time (cheb_chunk), so that the
// neighbour rows one pass gathers stay in cache: a vertex's neighbours are up to ~1000 rows away
// in the ICT ordering, and at B = 16, F = 128 a whole slot (77 MB) is far larger than the cache.
// Each value is still computed by the same row product, so chunking changes no result.
template <typename T>
void cheb_forward(const ChebGraph<T>& g, T* tcat, int64_t B, int64_t K, int64_t F) {
  const int64_t chunk = cheb_chunk(B, F);
  for (int64_t b0 = 0; b0 < B; b0 += chunk) {
    ChebLayout lay = ChebLayout::tcat(B, K, F);
    lay.batch = std::min(chunk, B - b0);
    T* base = tcat + b0 * lay.run_stride;
    for (int64_t k = 1; k < K; ++k) {
      const T* prev = k >= 2 ? base + (k - 2) * F : nullptr;
      cheb_forward_step(*g.op, base + (k - 1) * F, prev, base + k * F, T(k == 1 ? 1 : 2), lay);
    }
  }
}

// Reverse of cheb_forward: T_k = a_k L T_(k-1) - T_(k-2) sends its adjoint G_k to
// G_(k-1) += a_k L^T G_k and G_(k-2) -= G_k, from the highest order down.
template <typename T>
void cheb_backward(const ChebGraph<T>& g, T* gtcat, int64_t B, int64_t K, int64_t F) {
  const int64_t chunk = cheb_chunk(B, F);
  for (int64_t b0 = 0; b0 < B; b0 += chunk) {
    ChebLayout lay = ChebLayout::tcat(B, K, F);
    lay.batch = std::min(chunk, B - b0);
    T* base = gtcat + b0 * lay.run_stride;
    for (int64_t k = K - 1; k >= 1; --k) {
      T* lower2 = k >= 2 ? base + (k - 2) * F : nullptr;
      cheb_backward_step(*g.transpose, base + k * F, base + (k - 1) * F, lower2, T(k == 1 ? 1 : 2), lay);
    }
  }
}

// Slot-major buffers hold each mesh contiguously, so a chunk of meshes is an offset and a count.
template <typename T>
void cheb_clenshaw(const ChebGraph<T>& g, T* u, T* y, int64_t B, int64_t K, int64_t F) {
  const int64_t V = g.vertices(), slot = B * V * F;
  if (K == 1) {
    std::copy(u, u + slot, y);
    return;
  }
  const int64_t chunk = cheb_chunk(B, F);
  for (int64_t b0 = 0; b0 < B; b0 += chunk) {
    ChebLayout lay = ChebLayout::slots(std::min(chunk, B - b0), V, F);
    T* U = u + b0 * V * F;
    auto s = [&](int64_t k) { return U + k * slot; };
    for (int64_t k = K - 2; k >= 1; --k)  // b_k = U_k + 2 L b_(k+1) - b_(k+2), in slot k
      cheb_clenshaw_step(*g.op, s(k + 1), s(k), k + 2 <= K - 1 ? s(k + 2) : nullptr, s(k), T(2), lay);
    cheb_clenshaw_step(*g.op, s(1), s(0), K >= 3 ? s(2) : nullptr, y + b0 * V * F, T(1), lay);
  }
}

template <typename T>
void cheb_transposed_slots(const ChebGraph<T>& g, const T* g0, T* out, int64_t B, int64_t K, int64_t F) {
  const int64_t V = g.vertices(), slot = B * V * F;
  const int64_t chunk = cheb_chunk(B, F);
  for (int64_t b0 = 0; b0 < B; b0 += chunk) {
    ChebLayout lay = ChebLayout::slots(std::min(chunk, B - b0), V, F);
    auto s = [&](int64_t k) -> T* { return out + (k - 1) * slot + b0 * V * F; };  // T_k(L~^T) g0, k >= 1
    const T* G0 = g0 + b0 * V * F;
    for (int64_t k = 1; k < K; ++k)
      cheb_forward_step(*g.transpose, k == 1 ? G0 : s(k - 1), k == 1 ? nullptr : (k == 2 ? G0 : s(k - 2)), s(k),
                        T(k == 1 ? 1 : 2), lay);
  }
}

template <typename T>
void cheb_pack(const T* x, T* tcat, int64_t B, int64_t V, int64_t K, int64_t F) {
#pragma omp parallel for schedule(static) if (V * B * F >= kChebParallelMin)
  for (int64_t v = 0; v < V; ++v)
    for (int64_t b = 0; b < B; ++b)
      std::copy(x + (b * V + v) * F, x + (b * V + v + 1) * F, tcat + (v * B + b) * K * F);
}

template <typename T>
void cheb_unpack_add(const T* gtcat, T* dx, int64_t B, int64_t V, int64_t K, int64_t F) {
#pragma omp parallel for schedule(static) if (V * B * F >= kChebParallelMin)
  for (int64_t v = 0; v < V; ++v)
    for (int64_t b = 0; b < B; ++b) {
      const T* __restrict s = gtcat + (v * B + b) * K * F;
      T* __restrict d = dx + (b * V + v) * F;
      for (int64_t f = 0; f < F; ++f) d[f] += s[f];
    }
}

#define MG_CHEB_INSTANTIATE(T)                                                                                  \
  template struct ChebGraph<T>;                                                                                 \
  template Csr<T> csr_transpose(const Csr<T>&);                                                                 \
  template bool csr_is_symmetric(const Csr<T>&);                                                                \
  template void cheb_forward_step(const Csr<T>&, const T*, const T*, T*, T, const ChebLayout&);                 \
  template void cheb_backward_step(const Csr<T>&, const T*, T*, T*, T, const ChebLayout&);                      \
  template void cheb_clenshaw_step(const Csr<T>&, const T*, const T*, const T*, T*, T, const ChebLayout&);      \
  template void cheb_clenshaw(const ChebGraph<T>&, T*, T*, int64_t, int64_t, int64_t);                          \
  template void cheb_transposed_slots(const ChebGraph<T>&, const T*, T*, int64_t, int64_t, int64_t);            \
  template void cheb_forward(const ChebGraph<T>&, T*, int64_t, int64_t, int64_t);                               \
  template void cheb_backward(const ChebGraph<T>&, T*, int64_t, int64_t, int64_t);                              \
  template void cheb_pack(const T*, T*, int64_t, int64_t, int64_t, int64_t);                                    \
  template void cheb_unpack_add(const T*, T*, int64_t, int64_t, int64_t, int64_t);
MG_CHEB_INSTANTIATE(float)
MG_CHEB_INSTANTIATE(double)
#undef MG_CHEB_INSTANTIATE

}  // namespace mg::nn
