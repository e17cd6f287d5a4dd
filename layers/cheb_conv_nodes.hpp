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
// Theta first (Fout <= Fin): U_k = x Theta_k, one GEMM over all B*V rows per k into a slot-major
// buffer [K][B][V][Fout], then Clenshaw's recurrence y = sum_k T_k(L~) U_k (cheb_clenshaw). Nothing
// but x (already on the tape) is kept: backward runs the recurrence with L~^T on dY into an
// interleaved dU [B][V][K][Fout], dU_k = T_k(L~)^T dY, then dTheta_k += x^T dU_k and
// dx += dU_k Theta_k^T as one GEMM each. Sparse work on Fout
// channels, and the layer keeps no activation of its own -- the network's narrowing layers
// (128 -> 64, 64 -> 3, 256 -> 128) and its F -> F layers do less sparse work and hold less memory.
// The GEMM FLOPs are the same either way.
#include <algorithm>
#include <memory>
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
// inside, GCC 12 left the loop scalar: 15 % of a batch-16 step).
template <bool Leaky, typename T>
inline void finish_row(T* __restrict row, const T* __restrict bias, T c, int64_t Fout, T slope) {
  auto f = [slope](T v) { return act_value<Leaky>(v, slope); };
  if (bias) {
#pragma omp simd
    for (int64_t o = 0; o < Fout; ++o) row[o] = f(row[o] + bias[o]);
  } else {
#pragma omp simd
    for (int64_t o = 0; o < Fout; ++o) row[o] = f(row[o] + c);
  }
}

template <bool Leaky, typename T>
void finish_rows(T* yp, const T* bv, BiasKind kind, int64_t B, int64_t V, int64_t Fout, T slope) {
#pragma omp parallel for schedule(static) if (B * V * Fout >= kChebParallelMin)
  for (int64_t r = 0; r < B * V; ++r) {
    T* row = yp + r * Fout;
    if (kind == BiasKind::PerVertex) {
      finish_row<Leaky>(row, static_cast<const T*>(nullptr), bv[r % V], Fout, slope);
    } else if (kind == BiasKind::PerChannel) {
      finish_row<Leaky>(row, bv, T(0), Fout, slope);
    } else if constexpr (Leaky) {  // no bias: v itself (v + 0 would turn -0 into +0)
#pragma omp simd
      for (int64_t o = 0; o < Fout; ++o) row[o] = act_value<true>(row[o], slope);
    }
  }
}

// Runs the output pass on y; returns what the node's backward needs of y: a view of it with the
// activation (its sign), else nothing.
template <typename T>
ag::Tensor<T> finish_cheb(ag::Tensor<T>& y, const Var<T>& bias, BiasKind kind, ChebAct<T> act, int64_t B, int64_t V,
                          int64_t Fout) {
  const T* bv = kind == BiasKind::None ? nullptr : bias.value().data();
  if (act.leaky) finish_rows<true>(y.data(), bv, kind, B, V, Fout, act.slope);
  else if (kind != BiasKind::None) finish_rows<false>(y.data(), bv, kind, B, V, Fout, act.slope);
  return act.leaky ? ag::Tensor<T>::view(y.data(), y.shape()) : ag::Tensor<T>();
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
  ag::Tensor<T> gpre = act.leaky ? ag::Tensor<T>::uninit(gy.shape())
                                 : ag::Tensor<T>::view(const_cast<T*>(gy.data()), gy.shape());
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
        T rs = 0;
        for (int64_t o = 0; o < Fout; ++o) rs += d[o];
        p[r - k * kBiasBlock] = rs;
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
  for (int64_t b = 0; b < B; ++b) {
    ConstStridedMap<T> Tb(tcat->data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
    ag::gemm(y.mat(B * V, Fout).middleRows(b * V, V), Tb, th, false);
  }
  const ag::Tensor<T> yv = finish_cheb(y, bias, kind, act, B, V, Fout);

  auto backward = [graph, tcat, theta, kind, act, yv, B, V, K, Fin, Fout](const ag::Tensor<T>& gy_out,
                                                                          const std::vector<ag::Tensor<T>*>& gin) {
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
      cheb_unpack_add(gt.data(), gx->data(), B, V, K, Fin);
    }
  };
  return ag::record<T>("cheb_conv", std::move(y), cheb_inputs(x, theta, bias, kind), backward);
}

template <typename T>
Var<T> cheb_conv_theta_first(const std::shared_ptr<const ChebGraph<T>>& graph, const Var<T>& x, const Var<T>& theta,
                             const Var<T>& bias, BiasKind kind, ChebAct<T> act, int64_t K) {
  const int64_t V = graph->vertices(), B = x.shape()[0], Fin = x.shape()[2], Fout = theta.shape()[1], R = B * V;
  auto X = x.value().mat(R, Fin);
  auto th = theta.value().mat();
  auto y = ag::Tensor<T>::uninit({B, V, Fout});
  if (K == 1) {  // y = x Theta_0: no recurrence
    ag::gemm(y.mat(R, Fout), X, th, false);
  } else {
    auto u = ag::Tensor<T>::uninit({K, B, V, Fout});
    auto U = u.mat(K * R, Fout);
    for (int64_t k = 0; k < K; ++k) ag::gemm(U.middleRows(k * R, R), X, th.middleRows(k * Fin, Fin), false);
    cheb_clenshaw(*graph, u.data(), y.data(), B, K, Fout);
  }
  const ag::Tensor<T> yv = finish_cheb(y, bias, kind, act, B, V, Fout);

  auto backward = [graph, x, theta, kind, act, yv, B, V, K, Fin, Fout](const ag::Tensor<T>& gy_out,
                                                                       const std::vector<ag::Tensor<T>*>& gin) {
    const int64_t R = B * V;
    const ag::Tensor<T> gy = cheb_output_grad(gy_out, yv, act, kind, gin.size() > 2 ? gin[2] : nullptr, B, V, Fout);
    if (!gin[0] && !gin[1]) return;
    // dU_k = T_k(L~)^T dY, interleaved [B][V][K][Fout] (dU_0 = dY copied in): dTheta and dx are then
    // one GEMM each over all K slots. Per slot, X^T was packed and streamed K times, and dTheta
    // ran at 163 instead of 220 GFLOP/s (128 -> 128, 150 544 rows).
    ag::Tensor<T> du;
    const T* dup = gy.data();
    if (K > 1) {
      du = ag::Tensor<T>::uninit({B, V, K * Fout});
      cheb_transposed_interleaved(*graph, gy.data(), du.data(), B, K, Fout);
      dup = du.data();
    }
    Eigen::Map<const ag::RowMatrix<T>> DU(dup, R, K * Fout);
    auto th = theta.value().mat();
    if (ag::Tensor<T>* gth = gin[1]) {  // dTheta_k += X^T dU_k, as [Fin, K*Fout] = X^T DU
      ag::RowMatrix<T> d(Fin, K * Fout);
      ag::gemm(d, x.value().mat(R, Fin).transpose(), DU, false);
      auto gt = gth->mat(K * Fin, Fout);
      for (int64_t k = 0; k < K; ++k) gt.middleRows(k * Fin, Fin) += d.middleCols(k * Fout, Fout);
    }
    if (ag::Tensor<T>* gx = gin[0]) {  // dx += sum_k dU_k Theta_k^T = DU W, W's block k = Theta_k^T
      ag::RowMatrix<T> W(K * Fout, Fin);
      for (int64_t k = 0; k < K; ++k) W.middleRows(k * Fout, Fout) = th.middleRows(k * Fin, Fin).transpose();
      ag::gemm(gx->mat(R, Fin), DU, W, true);
    }
  };
  return ag::record<T>("cheb_conv", std::move(y), cheb_inputs(x, theta, bias, kind), backward);
}

}  // namespace detail
}  // namespace mg::nn
