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

// y [B*V, Fout] += bias (per channel [Fout] or per vertex [V, 1]), rows split over threads: a serial
// pass over a batch-16 activation (77 MB) left the second core idle for milliseconds per layer.
template <typename T>
void add_cheb_bias(ag::Tensor<T>& y, const ag::Tensor<T>& bias, BiasKind kind, int64_t B, int64_t V, int64_t Fout) {
  if (kind == BiasKind::None) return;
  const bool per_vertex = kind == BiasKind::PerVertex;
  const T* bv = bias.data();
  T* yp = y.data();
#pragma omp parallel for schedule(static) if (B * V * Fout >= kChebParallelMin)
  for (int64_t r = 0; r < B * V; ++r) {
    T* row = yp + r * Fout;
    if (per_vertex) {
      const T c = bv[r % V];
#pragma omp simd
      for (int64_t o = 0; o < Fout; ++o) row[o] += c;
    } else {
#pragma omp simd
      for (int64_t o = 0; o < Fout; ++o) row[o] += bv[o];
    }
  }
}

// gbias += the bias's share of gy [B*V, Fout]. Per channel: partial sums over fixed blocks of
// kBiasBlock rows, then the blocks in order, so the sum order does not depend on the thread count.
inline constexpr int64_t kBiasBlock = 512;

template <typename T>
void add_cheb_bias_grad(const ag::Tensor<T>& gy, ag::Tensor<T>* gbias, BiasKind kind, int64_t B, int64_t V,
                        int64_t Fout) {
  if (!gbias || kind == BiasKind::None) return;
  T* gb = gbias->data();
  const T* g = gy.data();
  const bool parallel = B * V * Fout >= kChebParallelMin;
  if (kind == BiasKind::PerChannel) {
    const int64_t rows = B * V, blocks = (rows + kBiasBlock - 1) / kBiasBlock;
    std::vector<T> part(size_t(blocks * Fout), T(0));
#pragma omp parallel for schedule(static) if (parallel)
    for (int64_t k = 0; k < blocks; ++k) {
      T* p = part.data() + k * Fout;
      for (int64_t r = k * kBiasBlock; r < std::min(rows, (k + 1) * kBiasBlock); ++r)
#pragma omp simd
        for (int64_t o = 0; o < Fout; ++o) p[o] += g[r * Fout + o];
    }
    for (int64_t k = 0; k < blocks; ++k)
      for (int64_t o = 0; o < Fout; ++o) gb[o] += part[size_t(k * Fout + o)];
    return;
  }
#pragma omp parallel for schedule(static) if (parallel)
  for (int64_t v = 0; v < V; ++v) {
    T s = 0;  // fixed order: mesh by mesh, channel by channel
    for (int64_t b = 0; b < B; ++b)
      for (int64_t o = 0; o < Fout; ++o) s += g[(b * V + v) * Fout + o];
    gb[v] += s;
  }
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
                              const Var<T>& bias, BiasKind kind, int64_t K) {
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
  if (kind != BiasKind::None) add_cheb_bias(y, bias.value(), kind, B, V, Fout);

  auto backward = [graph, tcat, theta, kind, B, V, K, Fin, Fout](const ag::Tensor<T>& gy,
                                                                 const std::vector<ag::Tensor<T>*>& gin) {
    const int64_t KF = K * Fin;
    auto G = gy.mat(B * V, Fout);
    if (ag::Tensor<T>* gth = gin[1]) {
      auto gt = gth->mat(KF, Fout);
      for (int64_t b = 0; b < B; ++b) {
        ConstStridedMap<T> Tb(tcat->data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
        ag::gemm(gt, Tb.transpose(), G.middleRows(b * V, V), true);
      }
    }
    add_cheb_bias_grad(gy, gin.size() > 2 ? gin[2] : nullptr, kind, B, V, Fout);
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
                             const Var<T>& bias, BiasKind kind, int64_t K) {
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
  if (kind != BiasKind::None) add_cheb_bias(y, bias.value(), kind, B, V, Fout);

  auto backward = [graph, x, theta, kind, B, V, K, Fin, Fout](const ag::Tensor<T>& gy,
                                                              const std::vector<ag::Tensor<T>*>& gin) {
    const int64_t R = B * V;
    add_cheb_bias_grad(gy, gin.size() > 2 ? gin[2] : nullptr, kind, B, V, Fout);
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
