#pragma once
// The parameter-free pieces of the paper's §3.2 networks (docs/model.md), named as its architecture reads.
// Each is a thin wrapper over one engine op (the op's forward and backward live in autograd/).
#include "autograd/autograd.hpp"

namespace mg::nn {

using ag::Var;

// The activations of docs/model.md: LeakyReLU with slope 0.1 unless said, tanh on outputs, sigmoid
// before the log-variance head; ReLU (LeakyReLU of slope 0) in COMA.
enum class Activation { None, LeakyRelu, Relu, Tanh, Sigmoid };
inline constexpr double kLeakySlope = 0.1;

template <typename T>
Var<T> activate(const Var<T>& x, Activation a) {
  switch (a) {
    case Activation::None: return x;
    case Activation::LeakyRelu: return ag::leaky_relu(x, T(kLeakySlope));
    case Activation::Relu: return ag::leaky_relu(x, T(0));
    case Activation::Tanh: return ag::tanh(x);
    case Activation::Sigmoid: return ag::sigmoid(x);
  }
  throw Error("activate: unknown activation");
}

// [B, V, F] -> [B, V*F] (the encoders' flatten before the dense layers).
template <typename T>
Var<T> flatten(const Var<T>& x) {
  if (x.shape().empty()) throw Error("flatten: a scalar has no batch dim");
  return ag::reshape(x, {x.shape()[0], -1});
}

// [B, V*F] -> [B, V, F] (the decoders' last dense layer back to per-vertex features).
template <typename T>
Var<T> unflatten(const Var<T>& x, int64_t V, int64_t F) {
  if (x.shape().size() != 2 || x.shape()[1] != V * F)
    throw Error(msg("unflatten: shape ", ag::shape_str(x.shape()), " is not [B, ", V * F, "] (V ", V, " x F ", F, ")"));
  return ag::reshape(x, {x.shape()[0], V, F});
}

// x <- f(x) + x (the fusion net's residual ChebConv blocks).
template <typename T>
Var<T> residual(const Var<T>& fx, const Var<T>& x) {
  return ag::add(fx, x);
}

// concat(G_id, G_exp) along the feature axis: [B, V, Fa] and [B, V, Fb] -> [B, V, Fa+Fb] (fusion input).
template <typename T>
Var<T> concat_features(const Var<T>& a, const Var<T>& b) {
  return ag::concat(std::vector<Var<T>>{a, b}, -1);
}

}  // namespace mg::nn
