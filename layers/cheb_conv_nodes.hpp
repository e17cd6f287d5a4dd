#pragma once
// The two tape nodes behind cheb_conv (layers/cheb_conv.hpp): the same layer
//   y_b = sum_k T_k(L~) x_b Theta_k + bias
// evaluated in two orders, which agree to rounding (tests/layers/test_cheb_conv.cpp):
//
// Expand first (Fout > Fin): pack x into slot 0 of Tcat [V][B][K][Fin], run the sparse recurrence
// for slots 1..K-1, then per mesh one GEMM Tcat_b (V x K*Fin, outer stride B*K*Fin) * Theta. The node
// keeps Tcat: dTheta += sum_b Tcat_b^T dY_b, dTcat_b = dY_b Theta^T, dx += slot 0 of the transposed
// recurrence run on dTcat. Sparse work on Fin channels, K*Fin values per vertex kept.
//
// Theta first (Fout <= Fin): U_k = x Theta_k for all k as ONE GEMM with the Theta_k side by side,
// into an interleaved buffer [B][V][K][Fout], then Clenshaw's recurrence y = sum_k T_k(L~) U_k in
// place (cheb_clenshaw), y landing in slot 0, which the output pass reads into the layer's y -- a
// group of meshes at a time (cheb_group), so that each group's U is read from cache. Nothing but x
// (already on the tape) is kept: backward runs the recurrence with L~^T on dY into an interleaved dU
// [G][V][K][Fout], dU_k = T_k(L~)^T dY, a group of meshes at a time, then dTheta_k += x^T dU_k and
// dx += dU_k Theta_k^T as one GEMM each for that group. Sparse work on Fout channels, and the layer keeps no activation
// of its own -- the network's narrowing layers (128 -> 64, 64 -> 3, 256 -> 128) and its F -> F layers
// do less sparse work and hold less memory.
// The GEMM FLOPs are the same either way.
#include <algorithm>
#include <memory>
#include <map>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include "layers/cheb_kernels.hpp"
#include "layers/param_store.hpp"

namespace mg::nn {

enum class BiasKind { None, PerChannel, PerVertex };

namespace detail {
template <typename T>
using StridedMap = Eigen::Map<ag::RowMatrix<T>, 0, Eigen::OuterStride<>>;
template <typename T>
using ConstStridedMap = Eigen::Map<const ag::RowMatrix<T>, 0, Eigen::OuterStride<>>;

// The layer's output pass: y = act(y + bias), bias per channel [Fout] or per vertex [V, 1] or
// none, act a LeakyReLU fused into the layer (cheb_conv's `leaky`) or nothing. Rows split over
// threads: a serial pass over a batch-16 activation (77 MB) left the second core idle for
// milliseconds per layer. The arithmetic is leaky_relu's own (v > 0 ? v : slope * v) on the same
// sums, so the fused layer gives the bits of leaky_relu(cheb_conv(..)).
template <typename T>
struct ChebAct {
  bool leaky = false;
  T slope = T(0);  // >= 0, so that sign(y) is the sign of the pre-activation (backward needs only y)
};

template <bool Leaky, typename T>
inline T act_value(T v, T slope) {
  if constexpr (Leaky) return v > 0 ? v : slope * v;
  else return v;
}

// One row of it, specialised so that each loop is a plain vectorisable one (with a runtime choice
// inside, GCC 12 left the loop scalar: 15 % of a batch-16 step). `src` is `dst` or another row.
template <bool Leaky, typename T>
inline void finish_row(T* dst, const T* src, const T* __restrict bias, T c, int64_t Fout, T slope) {
  auto f = [slope](T v) { return act_value<Leaky>(v, slope); };
  if (bias) {
#pragma omp simd
    for (int64_t o = 0; o < Fout; ++o) dst[o] = f(src[o] + bias[o]);
  } else {
#pragma omp simd
    for (int64_t o = 0; o < Fout; ++o) dst[o] = f(src[o] + c);
  }
}

// y [B*V rows][Fout] = act(src + bias), src's rows `stride` apart (src may be y itself, stride Fout).
template <bool Leaky, typename T>
void finish_rows(const T* src, int64_t stride, T* yp, const T* bv, BiasKind kind, int64_t B, int64_t V, int64_t Fout,
                 T slope) {
#pragma omp parallel for schedule(static) if (B * V * Fout >= kChebParallelMin)
  for (int64_t r = 0; r < B * V; ++r) {
    const T* in = src + r * stride;
    T* row = yp + r * Fout;
    if (kind == BiasKind::PerVertex) {
      finish_row<Leaky>(row, in, static_cast<const T*>(nullptr), bv[r % V], Fout, slope);
    } else if (kind == BiasKind::PerChannel) {
      finish_row<Leaky>(row, in, bv, T(0), Fout, slope);
    } else {  // no bias: v itself (v + 0 would turn -0 into +0)
#pragma omp simd
      for (int64_t o = 0; o < Fout; ++o) row[o] = act_value<Leaky>(in[o], slope);
    }
  }
}

// Runs the output pass on `meshes` meshes from `src` (rows `stride` apart; may be dst itself) into
// dst ([meshes][V][Fout]).
template <typename T>
void finish_cheb(T* dst, const T* src, int64_t stride, const Var<T>& bias, BiasKind kind, ChebAct<T> act,
                 int64_t meshes, int64_t V, int64_t Fout) {
  const T* bv = kind == BiasKind::None ? nullptr : bias.value().data();
  if (act.leaky || kind != BiasKind::None || src != dst)  // src read, dst written (autograd/profile.hpp)
    ag::OpProfile::add_bytes(2.0 * double(meshes * V * Fout) * sizeof(T));
  if (act.leaky) finish_rows<true>(src, stride, dst, bv, kind, meshes, V, Fout, act.slope);
  else if (kind != BiasKind::None || src != dst)
    finish_rows<false>(src, stride, dst, bv, kind, meshes, V, Fout, act.slope);
}

// What the node's backward needs of its output y: a view of it with the activation (its sign),
// else nothing.
template <typename T>
ag::Tensor<T> cheb_kept_output(ag::Tensor<T>& y, ChebAct<T> act) {
  return act.leaky ? ag::Tensor<T>::view(y.data(), y.shape()) : ag::Tensor<T>();
}

// The sum of a row's n values in a fixed order: 8 running lanes (value o into lane o % 8), the
// lanes added pairwise, then the tail. One running sum is a chain of dependent adds, 4 cycles per
// value, which the fusion net's per-vertex bias gradient pays on every row (bench/README.md,
// "Row sums in lanes").
template <typename T>
inline T row_sum(const T* __restrict d, int64_t n) {
  constexpr int64_t L = 8;
  T lane[L] = {};
  int64_t o = 0;
  for (; o + L <= n; o += L)
#pragma GCC unroll 8
    for (int64_t i = 0; i < L; ++i) lane[i] += d[o + i];
  T s = ((lane[0] + lane[4]) + (lane[2] + lane[6])) + ((lane[1] + lane[5]) + (lane[3] + lane[7]));
  for (; o < n; ++o) s += d[o];
  return s;
}

// Backward of that pass, in one sweep over fixed blocks of kBiasBlock rows: with the LeakyReLU, the
// gradient before it (gy * (y > 0 ? 1 : slope), leaky_relu's backward) goes to a new tensor that is
// returned; without, gy itself is returned. The bias gradient is summed from that gradient in the
// same sweep: per channel, partial sums per block, added block by block; per vertex, each row's sum
// over its channels, then per vertex the rows of meshes 0..B-1 in order. The sum orders do not
// depend on the thread count.
inline constexpr int64_t kBiasBlock = 512;

template <typename T>
ag::Tensor<T> cheb_output_grad(const ag::Tensor<T>& gy, const ag::Tensor<T>& y, ChebAct<T> act, BiasKind kind,
                               ag::Tensor<T>* gbias, int64_t B, int64_t V, int64_t Fout) {
  const bool bias = gbias && kind != BiasKind::None;
  // Without the activation the result is a view of gy (a Tensor copy would copy the data).
  ag::Tensor<T> gpre =
      act.leaky ? ag::Tensor<T>::uninit(gy.shape()) : ag::Tensor<T>::view(const_cast<T*>(gy.data()), gy.shape());
  // The sweep reads gy, and with the activation y too, writing the gradient before it (profile.hpp).
  if (act.leaky || bias) ag::OpProfile::add_bytes((act.leaky ? 3.0 : 1.0) * double(B * V * Fout) * sizeof(T));
  if (!act.leaky && !bias) return gpre;
  const T* g = gy.data();
  const T* yv = y.data();
  T* gp = act.leaky ? gpre.data() : nullptr;
  const T slope = act.slope;
  const int64_t rows = B * V, blocks = (rows + kBiasBlock - 1) / kBiasBlock;
  const int64_t width = kind == BiasKind::PerChannel ? Fout : kBiasBlock;  // per block: channel sums or row sums
  std::vector<T> part(bias ? size_t(blocks * width) : 0, T(0));
#pragma omp parallel for schedule(static) if (rows * Fout >= kChebParallelMin)
  for (int64_t k = 0; k < blocks; ++k) {
    T* p = bias ? part.data() + k * width : nullptr;
    for (int64_t r = k * kBiasBlock; r < std::min(rows, (k + 1) * kBiasBlock); ++r) {
      const T* d = g + r * Fout;
      if (gp) {
        const T* yr = yv + r * Fout;
        T* out = gp + r * Fout;
#pragma omp simd
        for (int64_t o = 0; o < Fout; ++o) out[o] = d[o] * (yr[o] > 0 ? T(1) : slope);
        d = out;
      }
      if (!p) continue;
      if (kind == BiasKind::PerChannel) {
#pragma omp simd
        for (int64_t o = 0; o < Fout; ++o) p[o] += d[o];
      } else {
        p[r - k * kBiasBlock] = row_sum(d, Fout);
      }
    }
  }
  if (bias) {
    T* gb = gbias->data();
    if (kind == BiasKind::PerChannel) {
      for (int64_t k = 0; k < blocks; ++k)
        for (int64_t o = 0; o < Fout; ++o) gb[o] += part[size_t(k * Fout + o)];
    } else {  // part holds the row sums in row order (block k, row i = row k*kBiasBlock + i)
      for (int64_t v = 0; v < V; ++v) {
        T sv = 0;
        for (int64_t b = 0; b < B; ++b) sv += part[size_t(b * V + v)];
        gb[v] += sv;
      }
    }
  }
  return gpre;
}

// The node's name, by size and order ("cheb_conv 9->128 expand first"), so that the tape's profile
// (ag::OpProfile) tells the network's layers apart. Names are interned: the tape keeps the pointer.
inline const char* cheb_op_name(int64_t Fin, int64_t Fout, bool theta_first) {
  static std::mutex mu;
  static std::map<std::tuple<int64_t, int64_t, bool>, std::string> names;
  std::lock_guard<std::mutex> lock(mu);
  std::string& name = names[{Fin, Fout, theta_first}];
  if (name.empty()) name = msg("cheb_conv ", Fin, "->", Fout, theta_first ? " theta first" : " expand first");
  return name.c_str();
}

// [Theta_0 | .. | Theta_(K-1)] ([Fin, K*Fout]) from theta's K stacked blocks ([K*Fin, Fout]): x times
// it is U, all K slots at once; dU times its transpose is dx.
template <typename T, typename M>
ag::RowMatrix<T> theta_side_by_side(const M& th, int64_t K, int64_t Fin, int64_t Fout) {
  ag::RowMatrix<T> cat(Fin, K * Fout);
  for (int64_t k = 0; k < K; ++k) cat.middleCols(k * Fout, Fout) = th.middleRows(k * Fin, Fin);
  return cat;
}

// The node's inputs: x, theta and, when there is one, the bias.
template <typename T>
std::vector<Var<T>> cheb_inputs(const Var<T>& x, const Var<T>& theta, const Var<T>& bias, BiasKind kind) {
  std::vector<Var<T>> inputs{x, theta};
  if (kind != BiasKind::None) inputs.push_back(bias);
  return inputs;
}

template <typename T>
Var<T> cheb_conv_expand_first(const std::shared_ptr<const ChebGraph<T>>& graph, const Var<T>& x, const Var<T>& theta,
                              const Var<T>& bias, BiasKind kind, ChebAct<T> act, int64_t K) {
  const int64_t V = graph->vertices(), B = x.shape()[0], Fin = x.shape()[2], Fout = theta.shape()[1], KF = K * Fin;
  auto tcat = std::make_shared<ag::Tensor<T>>(ag::Tensor<T>::uninit({V, B, KF}));
  cheb_pack(x.value().data(), tcat->data(), B, V, K, Fin);
  cheb_forward(*graph, tcat->data(), B, K, Fin);

  auto y = ag::Tensor<T>::uninit({B, V, Fout});
  auto th = theta.value().mat();
  for (int64_t b = 0; b < B; ++b) {  // each mesh's output pass while its y is in cache
    ConstStridedMap<T> Tb(tcat->data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
    ag::gemm(y.mat(B * V, Fout).middleRows(b * V, V), Tb, th, false);
    T* yb = y.data() + b * V * Fout;
    finish_cheb(yb, yb, Fout, bias, kind, act, 1, V, Fout);
  }
  const ag::Tensor<T> yv = cheb_kept_output(y, act);

  auto backward = [graph, tcat, theta, kind, act, yv, B, V, K, Fin, Fout](const ag::Tensor<T>& gy_out,
                                                                          const std::vector<ag::Tensor<T>*>& gin,
                                                                          const std::vector<bool>& fresh) {
    const int64_t KF = K * Fin;
    const ag::Tensor<T> gy = cheb_output_grad(gy_out, yv, act, kind, gin.size() > 2 ? gin[2] : nullptr, B, V, Fout);
    auto G = gy.mat(B * V, Fout);
    if (ag::Tensor<T>* gth = gin[1]) {
      auto gt = gth->mat(KF, Fout);
      for (int64_t b = 0; b < B; ++b) {
        ConstStridedMap<T> Tb(tcat->data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
        ag::gemm(gt, Tb.transpose(), G.middleRows(b * V, V), true);
      }
    }
    if (ag::Tensor<T>* gx = gin[0]) {
      auto gt = ag::Tensor<T>::uninit({V, B, KF});
      auto th = theta.value().mat();
      for (int64_t b = 0; b < B; ++b) {
        StridedMap<T> Gb(gt.data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
        ag::gemm(Gb, G.middleRows(b * V, V), th.transpose(), false);
      }
      cheb_backward(*graph, gt.data(), B, K, Fin);
      cheb_unpack_add(gt.data(), gx->data(), B, V, K, Fin, !fresh[0]);
    }
  };
  return ag::record_writing<T>(cheb_op_name(Fin, Fout, false), std::move(y), cheb_inputs(x, theta, bias, kind), {true},
                               backward);  // x's grad is stored into when fresh
}

template <typename T>
Var<T> cheb_conv_theta_first(const std::shared_ptr<const ChebGraph<T>>& graph, const Var<T>& x, const Var<T>& theta,
                             const Var<T>& bias, BiasKind kind, ChebAct<T> act, int64_t K) {
  const int64_t V = graph->vertices(), B = x.shape()[0], Fin = x.shape()[2], Fout = theta.shape()[1], R = B * V;
  auto X = x.value().mat(R, Fin);
  auto th = theta.value().mat();
  auto y = ag::Tensor<T>::uninit({B, V, Fout});
  const int64_t KF = K * Fout, G = cheb_group(B, V, KF, sizeof(T));
  if (K == 1) {  // y = x Theta_0: no recurrence
    ag::gemm(y.mat(R, Fout), X, th, false);
    finish_cheb(y.data(), y.data(), Fout, bias, kind, act, B, V, Fout);
  } else {
    // U = x [Theta_0 | .. | Theta_(K-1)] into interleaved rows: x is packed and streamed once, not K
    // times (per slot, 256 -> 128 ran at 159 GFLOP/s instead of 174, 64 -> 3 at 25 instead of 61).
    // A group of G meshes at a time goes through GEMM, recurrence and output pass while its U is in
    // cache (cheb_group).
    const ag::RowMatrix<T> cat = theta_side_by_side<T>(th, K, Fin, Fout);
    auto u = ag::Tensor<T>::uninit({G, V, KF});
    for (int64_t b0 = 0; b0 < B; b0 += G) {
      const int64_t nb = std::min(G, B - b0);
      ag::gemm(u.mat(G * V, KF).topRows(nb * V), X.middleRows(b0 * V, nb * V), cat, false);
      cheb_clenshaw(*graph, u.data(), nb, K, Fout);
      finish_cheb(y.data() + b0 * V * Fout, u.data(), KF, bias, kind, act, nb, V, Fout);  // slot 0
    }
  }
  const ag::Tensor<T> yv = cheb_kept_output(y, act);

  auto backward = [graph, x, theta, kind, act, yv, B, V, K, Fin, Fout, G](const ag::Tensor<T>& gy_out,
                                                                          const std::vector<ag::Tensor<T>*>& gin,
                                                                          const std::vector<bool>& fresh) {
    const int64_t R = B * V, KF = K * Fout;
    const bool add_dx = !fresh[0];  // every row of dx is written once below
    const ag::Tensor<T> gy = cheb_output_grad(gy_out, yv, act, kind, gin.size() > 2 ? gin[2] : nullptr, B, V, Fout);
    ag::Tensor<T>* gth = gin[1];
    ag::Tensor<T>* gx = gin[0];
    if (!gx && !gth) return;
    // dx += sum_k dU_k Theta_k^T = DU W, W = [Theta_0 | .. | Theta_(K-1)]^T (row-major, as BLAS takes it)
    ag::RowMatrix<T> W;
    if (gx) W = theta_side_by_side<T>(theta.value().mat(), K, Fin, Fout).transpose();
    // dU_k = T_k(L~)^T dY, interleaved [G][V][K][Fout] (dU_0 = dY copied in), a group of meshes at a
    // time: dTheta and dx are then one GEMM each over all K slots while that group's dU is in cache
    // (dTheta_k += X_g^T dU_k,g accumulated group by group in order). One GEMM over all slots packs
    // and streams X^T once, not K times; a group at a time, a large batch's dU never goes to memory
    // and back. A batch whose dU is small (the demo's 1000-vertex meshes) keeps it whole and forms
    // dTheta as one deep product, since per-group products of small meshes are short
    // (bench/README.md, "dTheta a group at a time").
    const auto X = x.value().mat(R, Fin);
    ag::RowMatrix<T> d;  // [Fin, K*Fout] = X^T DU, summed over the groups
    if (gth) d.resize(Fin, KF);
    if (K > 1) {
      const bool whole = gth && B * V * KF * int64_t(sizeof(T)) <= cheb_whole_du_bytes();
      ag::Tensor<T> du = ag::Tensor<T>::uninit({whole ? B : G, V, KF});
      for (int64_t b0 = 0; b0 < B; b0 += G) {
        const int64_t nb = std::min(G, B - b0);
        T* dg = du.data() + (whole ? b0 * V * KF : 0);
        cheb_transposed_interleaved(*graph, gy.data() + b0 * V * Fout, dg, nb, K, Fout);
        const Eigen::Map<const ag::RowMatrix<T>> DU(dg, nb * V, KF);
        if (gx) ag::gemm(gx->mat(R, Fin).middleRows(b0 * V, nb * V), DU, W, add_dx);
        if (gth && !whole) ag::gemm(d, X.middleRows(b0 * V, nb * V).transpose(), DU, b0 > 0);
      }
      if (whole) ag::gemm(d, X.transpose(), Eigen::Map<const ag::RowMatrix<T>>(du.data(), R, KF), false);
    } else {
      if (gx) ag::gemm(gx->mat(R, Fin), gy.mat(R, Fout), W, add_dx);
      if (gth) ag::gemm(d, X.transpose(), gy.mat(R, Fout), false);
    }
    if (gth) {
      auto gt = gth->mat(K * Fin, Fout);
      for (int64_t k = 0; k < K; ++k) gt.middleRows(k * Fin, Fin) += d.middleCols(k * Fout, Fout);
    }
  };
  return ag::record_writing<T>(cheb_op_name(Fin, Fout, true), std::move(y), cheb_inputs(x, theta, bias, kind), {true},
                               backward);  // x's grad is stored into when fresh
}

}  // namespace detail
}  // namespace mg::nn
