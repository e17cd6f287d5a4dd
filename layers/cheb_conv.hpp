#pragma once
// ChebConv (paper §3.2, docs/layers.md): y_b = sum_k (T_k(L~) x_b) Theta_k + bias, for B meshes sharing one graph.
//
//   x      [B, V, Fin]      input features
//   theta  [K*Fin, Fout]    Theta_0 .. Theta_(K-1) stacked by rows (block k = rows k*Fin ..)
//   bias   [Fout]           per channel, or [V, 1] per vertex (the fusion net), or none
//   y      [B, V, Fout]
//
// The whole layer is ONE tape node, evaluated theta first (Clenshaw) or expand first (the
// recurrence on x, then one GEMM): layers/cheb_conv_nodes.hpp says how and when.
#include <memory>
#include <string>

#include "layers/cheb_conv_nodes.hpp"
#include "layers/functional.hpp"
#include "layers/init.hpp"
#include "layers/param_store.hpp"

namespace mg::nn {

// Which order the layer is evaluated in (layers/cheb_conv_nodes.hpp). Auto: theta first when
// Fout <= Fin (less sparse work, no kept activation), expand first otherwise. The others exist so
// that tests can hold the two against each other and the reference.
enum class ChebOrder { Auto, ExpandFirst, ThetaFirst };

// What Auto picks for a layer of these sizes.
inline bool cheb_theta_first(int64_t Fin, int64_t Fout) { return Fout <= Fin; }

// The functional form. `bias` may be a null Var when kind == BiasKind::None. With `leaky`, the
// layer's output is LeakyReLU(y, *leaky) computed in the layer's own output pass (one pass over y
// fewer forward, and backward forms the pre-activation gradient and the bias gradient in one sweep),
// the same bits as leaky_relu(cheb_conv(..)); the slope must be >= 0.
template <typename T>
Var<T> cheb_conv(const std::shared_ptr<const ChebGraph<T>>& graph, const Var<T>& x, const Var<T>& theta,
                 const Var<T>& bias, BiasKind kind, ChebOrder order = ChebOrder::Auto, const T* leaky = nullptr) {
  if (!graph) throw Error("cheb_conv: no graph");
  const int64_t V = graph->vertices();
  const Shape& sx = x.shape();
  const Shape& st = theta.shape();
  if (sx.size() != 3 || sx[1] != V)
    throw Error(msg("cheb_conv: input shape ", ag::shape_str(sx), " is not [B, ", V, ", Fin] (the graph has ", V,
                    " vertices)"));
  const int64_t Fin = sx[2];
  if (st.size() != 2 || Fin == 0 || st[0] % Fin != 0 || st[0] == 0)
    throw Error(msg("cheb_conv: theta shape ", ag::shape_str(st), " is not [K*", Fin, ", Fout]"));
  const int64_t K = st[0] / Fin, Fout = st[1];
  const Shape want_bias = kind == BiasKind::PerChannel ? Shape{Fout} : Shape{V, 1};
  if (kind != BiasKind::None && (!bias.defined() || bias.shape() != want_bias))
    throw Error(msg("cheb_conv: bias shape ", bias.defined() ? ag::shape_str(bias.shape()) : "(none)", ", expected ",
                    ag::shape_str(want_bias)));
  if (leaky && !(*leaky >= T(0))) throw Error(msg("cheb_conv: a fused LeakyReLU needs a slope >= 0, got ", *leaky));
  const detail::ChebAct<T> act{leaky != nullptr, leaky ? *leaky : T(0)};
  const bool theta_first = order == ChebOrder::ThetaFirst || (order == ChebOrder::Auto && cheb_theta_first(Fin, Fout));
  return theta_first ? detail::cheb_conv_theta_first(graph, x, theta, bias, kind, act, K)
                     : detail::cheb_conv_expand_first(graph, x, theta, bias, kind, act, K);
}

// Instantiated once each, float in layers/cheb_conv.cpp and double in layers/cheb_conv_double.cpp
// (so the two compile in parallel), not in every file that uses the layer: each pulls in the
// layer's GEMM, Eigen product and kernel templates (bench/README.md, "One instantiation of cheb_conv").
extern template Var<float> cheb_conv<float>(const std::shared_ptr<const ChebGraph<float>>&, const Var<float>&,
                                            const Var<float>&, const Var<float>&, BiasKind, ChebOrder, const float*);
extern template Var<double> cheb_conv<double>(const std::shared_ptr<const ChebGraph<double>>&, const Var<double>&,
                                              const Var<double>&, const Var<double>&, BiasKind, ChebOrder,
                                              const double*);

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
  Var<T> operator()(const Var<T>& x) const { return apply(x, nullptr); }
  // act(layer(x)); a LeakyReLU or ReLU (slope 0) is fused into the layer (cheb_conv's `leaky`),
  // others follow it.
  Var<T> operator()(const Var<T>& x, Activation a) const {
    if (a != Activation::LeakyRelu && a != Activation::Relu) return activate(apply(x, nullptr), a);
    const T slope = a == Activation::Relu ? T(0) : T(kLeakySlope);
    return apply(x, &slope);
  }

  int64_t in() const { return in_; }
  int64_t out() const { return out_; }
  int64_t order() const { return K_; }
  const Param<T>& theta() const { return theta_; }
  const Param<T>& bias() const { return bias_; }

 private:
  Var<T> apply(const Var<T>& x, const T* leaky) const {
    return cheb_conv(graph_, x, theta_.var(), kind_ == BiasKind::None ? Var<T>() : bias_.var(), kind_, ChebOrder::Auto,
                     leaky);
  }

  std::shared_ptr<const ChebGraph<T>> graph_;
  int64_t in_ = 0, out_ = 0, K_ = 1;
  BiasKind kind_ = BiasKind::PerChannel;
  Param<T> theta_, bias_;
};

}  // namespace mg::nn
