// The Chebyshev CSR kernels (layout and determinism: cheb_kernels.hpp, docs/layers.md).
#include "layers/cheb_kernels.hpp"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <type_traits>
#include <vector>

#include "autograd/profile.hpp"
#include "layers/vec_lanes.hpp"

namespace mg::nn {

template <typename T>
Csr<T> csr_transpose(const Csr<T>& A) {
  std::vector<typename Csr<T>::Entry> entries = A.entries();
  for (auto& e : entries) e = {e.col, int32_t(e.row), e.val};
  return Csr<T>::from_entries(A.cols, A.rows, std::move(entries), "csr_transpose");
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

std::atomic<bool> plain_kernels{false};
std::atomic<int64_t> group_bytes{kChebGroupBytes};
std::atomic<int64_t> whole_du_bytes{kChebWholeDuBytes};

using detail::Lanes;
using detail::load;
using detail::store;
using detail::Vec;

// acc + w * x, fused where the target has an FMA: the scalar row sums spell it out because GCC's
// Zen tuning declines to contract a loop-carried chain held in one register (the F = 1 sums), while
// it does contract the plain path's in-memory accumulator -- the two would round differently
// (test_cheb_kernels_blocked.cpp holds them to the same bits).
template <typename T>
inline T madd(T acc, T w, T x) {
#ifdef __FMA__
  return std::fma(w, x, acc);
#else
  return acc + w * x;
#endif
}
// The vector chains spell out their FMA too: with AVX2, GCC's Zen tuning also splits a one-register
// chain of 256-bit FMAs (a block of one register, F = 8 or 24) into a multiply and an add.
template <typename T>
inline Vec<T> madd(Vec<T> acc, T w, Vec<T> x) {
  constexpr bool f32 = std::is_same_v<T, float>;
#if defined(__AVX512F__)
  if constexpr (f32) return (Vec<T>)_mm512_fmadd_ps((__m512)x, _mm512_set1_ps(w), (__m512)acc);
  else return (Vec<T>)_mm512_fmadd_pd((__m512d)x, _mm512_set1_pd(w), (__m512d)acc);
#elif defined(__FMA__)
  if constexpr (f32) return (Vec<T>)_mm256_fmadd_ps((__m256)x, _mm256_set1_ps(w), (__m256)acc);
  else return (Vec<T>)_mm256_fmadd_pd((__m256d)x, _mm256_set1_pd(w), (__m256d)acc);
#else
  return acc + w * x;
#endif
}

// The plain path, for any F: acc[b*F + f] = sum over the non-zeros (j, w) of row v, in CSR order
// starting from zero, of w * src[j][b][f]. The blocked path forms the same sums in the same order.
template <typename T>
inline void row_product(const Csr<T>& L, int64_t v, const T* __restrict src, T* __restrict acc, const ChebLayout& lay) {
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
      for (int64_t f = 0; f < F; ++f) a[f] = madd(a[f], w, s[f]);
    }
  }
}

// Every row v (OpenMP, static partition) forms its products once, then `emit(off, x)` writes the
// sums element by element (x a T), off being where the element lives in the buffers of `lay`.
template <typename T, typename Emit>
void sweep_rows_plain(const Csr<T>& L, const T* in, const ChebLayout& lay, const Emit& emit) {
  const int64_t V = L.rows, B = lay.batch, F = lay.width;
#pragma omp parallel if (V * B * F >= kChebParallelMin)
  {
    std::vector<T> acc(size_t(B * F));
    const Emit e = emit;  // a private copy per thread: its captures are read every row
#pragma omp for schedule(static)
    for (int64_t v = 0; v < V; ++v) {
      row_product(L, v, in, acc.data(), lay);
      for (int64_t b = 0; b < B; ++b) {
        const int64_t off = v * lay.row_stride + b * lay.run_stride;
        const T* ac = acc.data() + b * F;
#pragma omp simd
        for (int64_t f = 0; f < F; ++f) e(off + f, ac[f]);
      }
    }
  }
}

// The register paths: each (row v, mesh b) in column blocks of N units X -- X = Vec<T> (F a
// multiple of one vector register) or X = T (the network's narrow widths F = 1, 3, 9, 18, one block of F
// scalars) -- each block summing its non-zeros in registers and emitting from them. The plain
// path loads and stores its in-memory accumulator for every non-zero, which caps it at one
// store-and-reload per non-zero whether the data is in cache or not (bench/README.md, "Register
// accumulators").
template <typename X, int N, typename T, typename Emit>
void sweep_rows_regs(const Csr<T>& L, const T* in, const ChebLayout& lay, const Emit& emit) {
  constexpr int64_t lanes = int64_t(sizeof(X) / sizeof(T)), W = N * lanes;
  const int64_t V = L.rows, B = lay.batch, F = lay.width, rs = lay.row_stride;
  const int64_t* __restrict rp = L.row_ptr.data();
  const int32_t* __restrict col = L.col.data();
  const T* __restrict val = L.val.data();
#pragma omp parallel if (V * B * F >= kChebParallelMin)
  {
    const Emit e = emit;
#pragma omp for schedule(static)
    for (int64_t v = 0; v < V; ++v) {
      const int64_t begin = rp[v], end = rp[v + 1];
      for (int64_t b = 0; b < B; ++b)
        for (int64_t c0 = 0; c0 < F; c0 += W) {
          const T* __restrict src = in + b * lay.run_stride + c0;
          X acc[N];
#pragma GCC unroll 32
          for (int i = 0; i < N; ++i) acc[i] = X{};
          for (int64_t k = begin; k < end; ++k) {
            // Keeps the vectoriser off the k loop of the scalar blocks: it would gather across
            // non-zeros into an in-order reduction of separate multiplies and adds (GCC 12).
            asm volatile("");
            const T w = val[k];
            const T* __restrict s = src + int64_t(col[k]) * rs;
#pragma GCC unroll 32
            for (int i = 0; i < N; ++i) acc[i] = madd(acc[i], w, load<X>(s + i * lanes));
          }
          const int64_t off = v * rs + b * lay.run_stride + c0;
#pragma GCC unroll 32
          for (int i = 0; i < N; ++i) e(off + i * lanes, acc[i]);
        }
    }
  }
}

// The widest register block that divides F (8 registers = 128 floats is the network's widest
// sparse width; more would spill), else the plain path. Either path gives identical bits.
template <typename T, typename Emit>
void sweep_rows(const Csr<T>& L, const T* in, const ChebLayout& lay, const Emit& emit) {
  const int64_t F = lay.width, n = Lanes<T>::n;
  if (plain_kernels.load(std::memory_order_relaxed)) return sweep_rows_plain(L, in, lay, emit);
  switch (F) {
    case 1: return sweep_rows_regs<T, 1>(L, in, lay, emit);
    case 3: return sweep_rows_regs<T, 3>(L, in, lay, emit);
    case 9: return sweep_rows_regs<T, 9>(L, in, lay, emit);
    case 18: return sweep_rows_regs<T, 18>(L, in, lay, emit);
  }
  if (F % n != 0) return sweep_rows_plain(L, in, lay, emit);
  const int64_t regs = F / n;
  if (regs % 8 == 0) return sweep_rows_regs<Vec<T>, 8>(L, in, lay, emit);
  if (regs % 4 == 0) return sweep_rows_regs<Vec<T>, 4>(L, in, lay, emit);
  if (regs % 2 == 0) return sweep_rows_regs<Vec<T>, 2>(L, in, lay, emit);
  sweep_rows_regs<Vec<T>, 1>(L, in, lay, emit);
}

}  // namespace

namespace detail {
void set_cheb_plain_kernels(bool on) { plain_kernels.store(on); }
void set_cheb_group_bytes(int64_t bytes) { group_bytes.store(bytes > 0 ? bytes : kChebGroupBytes); }
void set_cheb_whole_du_bytes(int64_t bytes) { whole_du_bytes.store(bytes >= 0 ? bytes : kChebWholeDuBytes); }
int64_t cheb_whole_du_bytes() { return whole_du_bytes.load(std::memory_order_relaxed); }
}  // namespace detail

namespace {
// What the kernels must move, for the profile's roofline count (autograd/profile.hpp): `passes`
// whole slots of a layout streamed once each (neighbour gathers counted once), and the CSR arrays
// once per sparse product of a whole batch (not once per chunk: chunking is our choice).
template <typename T>
void count_slots(const Csr<T>& L, const ChebLayout& lay, int passes) {
  ag::OpProfile::add_bytes(double(passes) * double(L.rows * lay.batch * lay.width) * sizeof(T));
}
template <typename T>
void count_csr(const Csr<T>& L, int64_t products) {
  ag::OpProfile::add_bytes(double(products) *
                           (double(L.nnz()) * (sizeof(int32_t) + sizeof(T)) + double(L.rows + 1) * sizeof(int64_t)));
}
}  // namespace

int64_t cheb_group(int64_t B, int64_t V, int64_t KF, int64_t elem_bytes) {
  const int64_t per = V * KF * elem_bytes, limit = group_bytes.load(std::memory_order_relaxed);
  const int64_t g = std::max<int64_t>(1, std::min<int64_t>(B, per > 0 ? limit / per : B));
  const int64_t groups = (B + g - 1) / g;
  return (B + groups - 1) / groups;
}

template <typename T>
void cheb_clenshaw_step(const Csr<T>& L, const T* in, const T* add, const T* sub, T* out, T a, const ChebLayout& lay) {
  count_slots(L, lay, 2 + (add ? 1 : 0) + (sub ? 1 : 0));  // in, out, and add / sub when given
  // The emits are generic over X = T (plain path) or Vec<T> (blocked path) and spell the same
  // arithmetic, so both paths contract it into the same FMAs.
  if (add && sub)
    sweep_rows(L, in, lay, [=](int64_t off, auto ac) {
      using X = decltype(ac);  // out may alias add: the element is read, then written
      store(out + off, a * ac + load<X>(add + off) - load<X>(sub + off));
    });
  else if (add)
    sweep_rows(L, in, lay, [=](int64_t off, auto ac) {
      using X = decltype(ac);
      store(out + off, a * ac + load<X>(add + off));
    });
  else if (sub)
    sweep_rows(L, in, lay, [=](int64_t off, auto ac) {
      using X = decltype(ac);
      store(out + off, a * ac - load<X>(sub + off));
    });
  else sweep_rows(L, in, lay, [=](int64_t off, auto ac) { store(out + off, a * ac); });
}

template <typename T>
void cheb_forward_step(const Csr<T>& L, const T* in, const T* prev, T* out, T a, const ChebLayout& lay) {
  cheb_clenshaw_step(L, in, static_cast<const T*>(nullptr), prev, out, a, lay);
}

template <typename T>
void cheb_backward_step(const Csr<T>& Lt, const T* g_k, T* g_lower, T* g_lower2, T a, const ChebLayout& lay) {
  count_slots(Lt, lay, 3 + (g_lower2 ? 2 : 0));  // g_k read, g_lower (and g_lower2) read and written
  if (g_lower2)
    // Row v of g_k is only read here and by neighbours' gathers, never written: no race.
    sweep_rows(Lt, g_k, lay, [=](int64_t off, auto ac) {
      using X = decltype(ac);
      store(g_lower + off, load<X>(g_lower + off) + a * ac);
      store(g_lower2 + off, load<X>(g_lower2 + off) - load<X>(g_k + off));
    });
  else
    sweep_rows(Lt, g_k, lay, [=](int64_t off, auto ac) {
      using X = decltype(ac);
      store(g_lower + off, load<X>(g_lower + off) + a * ac);
    });
}

// The meshes of a batch go through the recurrence a few at a time (cheb_chunk), so that the
// neighbour rows one pass gathers stay in cache: a vertex's neighbours are up to 8130 rows away
// in the ICT ordering (half within 24), and at B = 16, F = 128 a whole slot (77 MB) is far larger
// than the cache, one mesh's (4.8 MB) is not.
// Each value is still computed by the same row product, so chunking changes no result.
template <typename T>
void cheb_forward(const ChebGraph<T>& g, T* tcat, int64_t B, int64_t K, int64_t F) {
  count_csr(*g.op, K - 1);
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
  count_csr(*g.transpose, K - 1);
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

// Interleaved buffers hold each mesh contiguously too ([B][V][K][F]), so a chunk of meshes is an
// offset and a count; slot k of a row is at k * F.
template <typename T>
void cheb_clenshaw(const ChebGraph<T>& g, T* u, int64_t B, int64_t K, int64_t F) {
  if (K == 1) return;  // y = U_0, already in slot 0
  count_csr(*g.op, K - 1);
  const int64_t V = g.vertices(), KF = K * F, chunk = cheb_chunk(B, F);
  for (int64_t b0 = 0; b0 < B; b0 += chunk) {
    const ChebLayout lay = ChebLayout::interleaved(std::min(chunk, B - b0), V, K, F);
    T* base = u + b0 * V * KF;
    auto s = [&](int64_t k) { return base + k * F; };
    for (int64_t k = K - 2; k >= 1; --k)  // b_k = U_k + 2 L b_(k+1) - b_(k+2), in slot k
      cheb_clenshaw_step(*g.op, s(k + 1), s(k), k + 2 <= K - 1 ? s(k + 2) : nullptr, s(k), T(2), lay);
    cheb_clenshaw_step(*g.op, s(1), s(0), K >= 3 ? s(2) : nullptr, s(0), T(1), lay);  // y, over U_0
  }
}

// Interleaved rows, so the products with dU that follow are one GEMM each (cheb_conv_nodes.hpp).
// Slot 0 is g0's copy; the recurrence then reads and writes the slots of one row block.
template <typename T>
void cheb_transposed_interleaved(const ChebGraph<T>& g, const T* g0, T* out, int64_t B, int64_t K, int64_t F) {
  const int64_t V = g.vertices(), KF = K * F;
  ag::OpProfile::add_bytes(2.0 * double(B * V * F) * sizeof(T));  // the copy of g0 into slot 0
  count_csr(*g.transpose, K - 1);
#pragma omp parallel for schedule(static) if (B * V * F >= kChebParallelMin)
  for (int64_t r = 0; r < B * V; ++r) std::copy(g0 + r * F, g0 + (r + 1) * F, out + r * KF);
  const int64_t chunk = cheb_chunk(B, F);
  for (int64_t b0 = 0; b0 < B; b0 += chunk) {
    const ChebLayout lay = ChebLayout::interleaved(std::min(chunk, B - b0), V, K, F);
    T* base = out + b0 * V * KF;
    for (int64_t k = 1; k < K; ++k)
      cheb_forward_step(*g.transpose, base + (k - 1) * F, k >= 2 ? base + (k - 2) * F : nullptr, base + k * F,
                        T(k == 1 ? 1 : 2), lay);
  }
}

template <typename T>
void cheb_pack(const T* x, T* tcat, int64_t B, int64_t V, int64_t K, int64_t F) {
  ag::OpProfile::add_bytes(2.0 * double(B * V * F) * sizeof(T));  // x read, slot 0 written
#pragma omp parallel for schedule(static) if (V * B * F >= kChebParallelMin)
  for (int64_t v = 0; v < V; ++v)
    for (int64_t b = 0; b < B; ++b) std::copy(x + (b * V + v) * F, x + (b * V + v + 1) * F, tcat + (v * B + b) * K * F);
}

template <typename T>
void cheb_unpack_add(const T* gtcat, T* dx, int64_t B, int64_t V, int64_t K, int64_t F, bool add) {
  // slot 0 read, dx read (when added to) and written
  ag::OpProfile::add_bytes((add ? 3.0 : 2.0) * double(B * V * F) * sizeof(T));
#pragma omp parallel for schedule(static) if (V * B * F >= kChebParallelMin)
  for (int64_t v = 0; v < V; ++v)
    for (int64_t b = 0; b < B; ++b) {
      const T* __restrict s = gtcat + (v * B + b) * K * F;
      T* __restrict d = dx + (b * V + v) * F;
      if (add)
        for (int64_t f = 0; f < F; ++f) d[f] += s[f];
      else std::copy(s, s + F, d);
    }
}

#define MG_CHEB_INSTANTIATE(T)                                                                             \
  template struct ChebGraph<T>;                                                                            \
  template Csr<T> csr_transpose(const Csr<T>&);                                                            \
  template bool csr_is_symmetric(const Csr<T>&);                                                           \
  template void cheb_forward_step(const Csr<T>&, const T*, const T*, T*, T, const ChebLayout&);            \
  template void cheb_backward_step(const Csr<T>&, const T*, T*, T*, T, const ChebLayout&);                 \
  template void cheb_clenshaw_step(const Csr<T>&, const T*, const T*, const T*, T*, T, const ChebLayout&); \
  template void cheb_clenshaw(const ChebGraph<T>&, T*, int64_t, int64_t, int64_t);                         \
  template void cheb_transposed_interleaved(const ChebGraph<T>&, const T*, T*, int64_t, int64_t, int64_t); \
  template void cheb_forward(const ChebGraph<T>&, T*, int64_t, int64_t, int64_t);                          \
  template void cheb_backward(const ChebGraph<T>&, T*, int64_t, int64_t, int64_t);                         \
  template void cheb_pack(const T*, T*, int64_t, int64_t, int64_t, int64_t);                               \
  template void cheb_unpack_add(const T*, T*, int64_t, int64_t, int64_t, int64_t, bool);
MG_CHEB_INSTANTIATE(float)
MG_CHEB_INSTANTIATE(double)
#undef MG_CHEB_INSTANTIATE

}  // namespace mg::nn
