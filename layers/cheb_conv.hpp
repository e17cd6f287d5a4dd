#pragma once
// ChebConv (SPEC §4): y_b = sum_k (T_k(L~) x_b) Theta_k + bias, for B meshes sharing one graph.
//
//   x      [B, V, Fin]      input features
//   theta  [K*Fin, Fout]    Theta_0 .. Theta_(K-1) stacked by rows (block k = rows k*Fin ..)
//   bias   [Fout]           per channel, or [V, 1] per vertex (the fusion net), or none
//   y      [B, V, Fout]
//
// The whole layer is ONE tape node. Forward: pack x into slot 0 of Tcat [V][B][K][Fin], run the
// sparse recurrence (cheb_kernels.hpp) for slots 1..K-1, then per mesh one GEMM
// Tcat_b (V x K*Fin, outer stride B*K*Fin) * theta. The node keeps Tcat, which its backward needs:
//   dtheta += sum_b Tcat_b^T dY_b,   dbias += sums of dY,   dTcat_b = dY_b theta^T,
//   dx += slot 0 of the transposed recurrence run on dTcat.
#include <memory>
#include <string>

#include "layers/cheb_kernels.hpp"
#include "layers/init.hpp"
#include "layers/param_store.hpp"

namespace mg::nn {

enum class BiasKind { None, PerChannel, PerVertex };

namespace detail {
template <typename T>
using StridedMap = Eigen::Map<ag::RowMatrix<T>, 0, Eigen::OuterStride<>>;
template <typename T>
using ConstStridedMap = Eigen::Map<const ag::RowMatrix<T>, 0, Eigen::OuterStride<>>;
}  // namespace detail

// The functional form. `bias` may be a null Var when kind == BiasKind::None.
template <typename T>
Var<T> cheb_conv(const std::shared_ptr<const ChebGraph<T>>& graph, const Var<T>& x, const Var<T>& theta,
                 const Var<T>& bias, BiasKind kind) {
  if (!graph) throw Error("cheb_conv: no graph");
  const int64_t V = graph->vertices();
  const Shape& sx = x.shape();
  const Shape& st = theta.shape();
  if (sx.size() != 3 || sx[1] != V)
    throw Error(msg("cheb_conv: input shape ", ag::shape_str(sx), " is not [B, ", V, ", Fin] (the graph has ", V, " vertices)"));
  const int64_t B = sx[0], Fin = sx[2];
  if (st.size() != 2 || Fin == 0 || st[0] % Fin != 0 || st[0] == 0)
    throw Error(msg("cheb_conv: theta shape ", ag::shape_str(st), " is not [K*", Fin, ", Fout]"));
  const int64_t K = st[0] / Fin, Fout = st[1], KF = K * Fin;
  const Shape want_bias = kind == BiasKind::PerChannel ? Shape{Fout} : Shape{V, 1};
  if (kind != BiasKind::None && (!bias.defined() || bias.shape() != want_bias))
    throw Error(msg("cheb_conv: bias shape ", bias.defined() ? ag::shape_str(bias.shape()) : "(none)", ", expected ",
                    ag::shape_str(want_bias)));

  auto tcat = std::make_shared<Tensor<T>>(Tensor<T>::uninit({V, B, KF}));
  cheb_pack(x.value().data(), tcat->data(), B, V, K, Fin);
  cheb_forward(*graph, tcat->data(), B, K, Fin);

  auto y = Tensor<T>::uninit({B, V, Fout});
  auto th = theta.value().mat();
  for (int64_t b = 0; b < B; ++b) {
    detail::ConstStridedMap<T> Tb(tcat->data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
    ag::gemm(y.mat(B * V, Fout).middleRows(b * V, V), Tb, th, false);
  }
  if (kind == BiasKind::PerChannel) {
    y.mat(B * V, Fout).rowwise() += bias.value().mat(1, Fout).row(0);
  } else if (kind == BiasKind::PerVertex) {
    const T* bv = bias.value().data();
    T* yp = y.data();
#pragma omp parallel for schedule(static) if (B * V * Fout >= kChebParallelMin)
    for (int64_t r = 0; r < B * V; ++r)
      for (int64_t o = 0; o < Fout; ++o) yp[r * Fout + o] += bv[r % V];
  }

  std::vector<Var<T>> inputs{x, theta};
  if (kind != BiasKind::None) inputs.push_back(bias);
  auto backward = [graph, tcat, theta, kind, B, V, K, Fin, Fout](const Tensor<T>& gy,
                                                                 const std::vector<Tensor<T>*>& gin) {
    const int64_t KF = K * Fin;
    auto G = gy.mat(B * V, Fout);
    if (Tensor<T>* gth = gin[1]) {
      auto gt = gth->mat(KF, Fout);
      for (int64_t b = 0; b < B; ++b) {
        detail::ConstStridedMap<T> Tb(tcat->data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
        ag::gemm(gt, Tb.transpose(), G.middleRows(b * V, V), true);
      }
    }
    if (kind == BiasKind::PerChannel && gin[2]) {
      gin[2]->mat(1, Fout) += G.colwise().sum();
    } else if (kind == BiasKind::PerVertex && gin[2]) {
      T* gb = gin[2]->data();
#pragma omp parallel for schedule(static) if (B * V * Fout >= kChebParallelMin)
      for (int64_t v = 0; v < V; ++v) {
        T s = 0;  // fixed order: mesh by mesh, channel by channel
        for (int64_t b = 0; b < B; ++b)
          for (int64_t o = 0; o < Fout; ++o) s += gy[(b * V + v) * Fout + o];
        gb[v] += s;
      }
    }
    if (Tensor<T>* gx = gin[0]) {
      auto gt = Tensor<T>::uninit({V, B, KF});
      auto th = theta.value().mat();
      for (int64_t b = 0; b < B; ++b) {
        detail::StridedMap<T> Gb(gt.data() + b * KF, V, KF, Eigen::OuterStride<>(B * KF));
        ag::gemm(Gb, G.middleRows(b * V, V), th.transpose(), false);
      }
      cheb_backward(*graph, gt.data(), B, K, Fin);
      cheb_unpack_add(gt.data(), gx->data(), B, V, K, Fin);
    }
  };
  return ag::record<T>("cheb_conv", std::move(y), std::move(inputs), backward);
}

// The module: owns theta (Glorot-uniform per Theta_k block, fan Fin -> Fout, as PyTorch
// Geometric's ChebConv) and a zero bias, registered as NAME.theta and NAME.bias.
template <typename T>
class ChebConv {
 public:
  ChebConv() = default;
  ChebConv(ParamStore<T>& store, const std::string& name, std::shared_ptr<const ChebGraph<T>> graph, int64_t in,
           int64_t out, int64_t K, BiasKind bias, ag::Rng& rng)
      : graph_(std::move(graph)), in_(in), out_(out), K_(K), kind_(bias) {
    if (!graph_) throw Error(msg(name, ": ChebConv needs a graph"));
    if (in <= 0 || out <= 0 || K <= 0)
      throw Error(msg(name, ": ChebConv sizes in ", in, ", out ", out, ", K ", K, " must be positive"));
    auto theta = glorot_uniform<T>({K * in, out}, in, out, rng);
    theta_ = store.add(name + ".theta", std::move(theta));
    if (bias == BiasKind::PerChannel) bias_ = store.add(name + ".bias", zeros<T>({out}));
    if (bias == BiasKind::PerVertex) bias_ = store.add(name + ".bias", zeros<T>({graph_->vertices(), 1}));
  }

  // x [B, V, in] -> [B, V, out]
  Var<T> operator()(const Var<T>& x) const {
    return cheb_conv(graph_, x, theta_.var(), kind_ == BiasKind::None ? Var<T>() : bias_.var(), kind_);
  }

  int64_t in() const { return in_; }
  int64_t out() const { return out_; }
  int64_t order() const { return K_; }
  const Param<T>& theta() const { return theta_; }
  const Param<T>& bias() const { return bias_; }

 private:
  std::shared_ptr<const ChebGraph<T>> graph_;
  int64_t in_ = 0, out_ = 0, K_ = 1;
  BiasKind kind_ = BiasKind::PerChannel;
  Param<T> theta_, bias_;
};

}  // namespace mg::nn
