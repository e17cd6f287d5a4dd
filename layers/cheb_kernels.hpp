#pragma once
// The hand-written sparse kernels of the Chebyshev graph convolution (paper §3.2, docs/layers.md):
//   T_0 x = x,  T_1 x = L~ x,  T_k x = 2 L~ T_(k-1) x - T_(k-2) x,
// applied by the recurrence (T_k is never materialised), batched over B meshes sharing one graph,
// and the transposed recurrence that carries the gradient back to x.
//
// Memory layout (docs/layers.md): one buffer "Tcat" of shape [V][B][K][F] (row-major), i.e. vertex
// row v holds, for each mesh b, the concatenated features [T_0x | T_1x | ... | T_(K-1)x] of that
// vertex. Why: the sparse product gathers whole neighbour rows (B runs of F contiguous values, all
// within one contiguous B*K*F block), and the dense part of ChebConv is then, per mesh b, ONE GEMM of
// the V x (K*F) matrix (outer stride B*K*F) with Theta [K*F, Fout], with no repacking in between.
//
// The theta-first evaluation works on interleaved buffers [B][V][K][F] instead (cheb_clenshaw and its
// adjoint cheb_transposed_interleaved): row (b, v) holds all K slots of one vertex, so the GEMM
// before the recurrence (x times all K Theta_k side by side) and the two after its adjoint (dx and
// dTheta) are one product each over all the rows of a group of meshes (cheb_group).
//
// Determinism: OpenMP over rows with a static partition; each output row is computed by one thread,
// summing its non-zeros in CSR order. No atomics, no cross-row reduction, so results are
// bit-identical across runs and across thread counts.
#include <cstdint>
#include <memory>

#include "autograd/base/csr.hpp"

namespace mg::nn {

// Below this many values per slot (V*B*F) a kernel runs on one thread: an OpenMP region costs
// microseconds (milliseconds on a contended machine), more than the whole product of a tiny graph.
// Either path computes every row identically, so the results do not depend on it.
inline constexpr int64_t kChebParallelMin = 16384;

// How many meshes of a batch one pass of the recurrence handles (cheb_kernels.cpp says why):
// about kChebChunkValues values per vertex row: 128 (one mesh at F = 128, two at F = 64), the
// fastest measured at B = 16 (bench/README.md, "Chebyshev chunk size").
inline constexpr int64_t kChebChunkValues = 128;
inline int64_t cheb_chunk(int64_t B, int64_t F) {
  const int64_t c = F > 0 ? kChebChunkValues / F : B;
  return c < 1 ? 1 : (c > B ? B : c);
}

// How many meshes of a batch the theta-first layer takes through GEMM, recurrence and output pass
// in one go (and, backward, through the adjoint recurrence and the dx product): as many as keep the
// group's interleaved buffer (V * KF values of elem_bytes a mesh) within kChebGroupBytes, at least
// one, the groups as even as they go. One mesh at a time, its U (7-14 MB at V = 9409) is still in
// cache when the recurrence and the output pass read it, and its dU when dx's product does
// (bench/README.md, "Chebyshev groups"). Narrow layers (K*F of a few channels) take
// the whole batch at once, as the parallel passes over one small mesh would cost more than they do.
inline constexpr int64_t kChebGroupBytes = int64_t(1) << 20;
// Up to this many bytes of a batch's dU, the theta-first backward keeps all of it and forms dTheta
// as one product over the batch; above, dTheta is summed a group at a time (cheb_conv_nodes.hpp).
inline constexpr int64_t kChebWholeDuBytes = int64_t(32) << 20;
int64_t cheb_group(int64_t B, int64_t V, int64_t KF, int64_t elem_bytes);

// Where the rows of one Chebyshev slot live inside a [V][B][K][F]-style buffer: row v of mesh b is
// `width` contiguous values at base + v * row_stride + b * run_stride.
struct ChebLayout {
  int64_t batch = 1;       // B: meshes sharing the graph
  int64_t width = 0;       // F: features per vertex and mesh
  int64_t row_stride = 0;  // distance between vertex rows (B*K*F for Tcat)
  int64_t run_stride = 0;  // distance between the meshes of one row (K*F for Tcat)

  // The layout of slot k of a Tcat buffer [V][B][K][F] (the slot offset is k * F).
  static ChebLayout tcat(int64_t B, int64_t K, int64_t F) { return {B, F, B * K * F, K * F}; }
  // The layout of slot k of an interleaved buffer [B][V][K][F] (the slot offset is k * F).
  static ChebLayout interleaved(int64_t B, int64_t V, int64_t K, int64_t F) { return {B, F, K * F, V * K * F}; }
};

// The scaled Laplacian L~ and its transpose, checked once. For our graphs L~ is symmetric and
// `transpose` is the same object; a non-symmetric operator gets its explicit transpose so that the
// backward kernel (which needs L~^T) stays correct.
template <typename T>
struct ChebGraph {
  std::shared_ptr<const Csr<T>> op;         // L~, #V by #V
  std::shared_ptr<const Csr<T>> transpose;  // L~^T (== op when symmetric)
  bool symmetric = false;

  explicit ChebGraph(Csr<T> L);
  int64_t vertices() const { return op->rows; }
};

// Exact transpose of a CSR matrix (columns stay ascending).
template <typename T>
Csr<T> csr_transpose(const Csr<T>& A);

// True when A equals its transpose exactly (structure and values).
template <typename T>
bool csr_is_symmetric(const Csr<T>& A);

// One forward step, for every row v and mesh b:  out = a * (L in) - prev   (prev == nullptr: out = a * (L in)).
// in/out/prev point at the first row of their slot; all three use `lay`. `out` must not alias `in`.
template <typename T>
void cheb_forward_step(const Csr<T>& L, const T* in, const T* prev, T* out, T a, const ChebLayout& lay);

// One backward step (the adjoint of a forward step with prev = the slot two below):
//   g_lower += a * (L^T g_k)   and, if g_lower2 != nullptr,   g_lower2 -= g_k.
// Pass Lt = L^T. g_k must not alias the other two.
template <typename T>
void cheb_backward_step(const Csr<T>& Lt, const T* g_k, T* g_lower, T* g_lower2, T a, const ChebLayout& lay);

// One Clenshaw step (the theta-first evaluation), for every row v and mesh b:
//   out = a * (L in) + add - sub      (sub == nullptr: no subtraction).
// `out` may alias `add` (a row reads its add value before writing); neither may alias `in`.
template <typename T>
void cheb_clenshaw_step(const Csr<T>& L, const T* in, const T* add, const T* sub, T* out, T a, const ChebLayout& lay);

// Theta first (Clenshaw's recurrence), on an interleaved buffer u [B][V][K][F] (row (b, v) holds
// U_0 .. U_(K-1) of that vertex, U_k = x Theta_k: one GEMM x [Theta_0 | .. | Theta_(K-1)] fills it):
//   y = sum_k T_k(L~) U_k,   via b_(K-1) = U_(K-1),  b_k = U_k + 2 L~ b_(k+1) - b_(k+2),
//   y = U_0 + L~ b_1 - b_2, written over slot 0 (row stride K*F); slots 1..K-2 end up holding the b_k.
template <typename T>
void cheb_clenshaw(const ChebGraph<T>& g, T* u, int64_t B, int64_t K, int64_t F);

// The recurrence with L~^T, the adjoint of cheb_clenshaw (dU_k = T_k(L~)^T dy): given g0 ([B][V][F]),
// fills out ([B][V][K][F], interleaved: row (b, v) holds slots 0..K-1) with slot k = T_k(L~^T) g0,
// slot 0 being a copy of g0.
template <typename T>
void cheb_transposed_interleaved(const ChebGraph<T>& g, const T* g0, T* out, int64_t B, int64_t K, int64_t F);

// Fills slots 1..K-1 of tcat ([V][B][K][F], slot 0 already holding x) by the recurrence.
template <typename T>
void cheb_forward(const ChebGraph<T>& g, T* tcat, int64_t B, int64_t K, int64_t F);

// Given dLoss/dT_k x in every slot of gtcat ([V][B][K][F]), runs the transposed recurrence in place;
// afterwards slot 0 holds dLoss/dx (the other slots are overwritten with intermediate adjoints).
template <typename T>
void cheb_backward(const ChebGraph<T>& g, T* gtcat, int64_t B, int64_t K, int64_t F);

namespace detail {
// For tests: true sends every kernel through the plain row loop (any F, accumulator in memory)
// instead of the register-blocked one used when F is a multiple of one vector register, so the two can be
// compared bit for bit (tests/layers/test_cheb_kernels.cpp). Not for concurrent use with kernels.
void set_cheb_plain_kernels(bool on);
// For tests: the group size limit of cheb_group in bytes (<= 0 restores kChebGroupBytes), so that
// small test graphs also run the layer a mesh at a time. Not for concurrent use with kernels.
void set_cheb_group_bytes(int64_t bytes);
// For tests: the kChebWholeDuBytes limit (< 0 restores it; 0 sums dTheta a group at a time always).
void set_cheb_whole_du_bytes(int64_t bytes);
int64_t cheb_whole_du_bytes();
}  // namespace detail

// x [B][V][F] -> slot 0 of tcat [V][B][K][F].
template <typename T>
void cheb_pack(const T* x, T* tcat, int64_t B, int64_t V, int64_t K, int64_t F);

// dx [B][V][F] += slot 0 of gtcat [V][B][K][F]; with add false, dx = it (a fresh grad).
template <typename T>
void cheb_unpack_add(const T* gtcat, T* dx, int64_t B, int64_t V, int64_t K, int64_t F, bool add);

}  // namespace mg::nn
