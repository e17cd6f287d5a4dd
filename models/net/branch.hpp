#pragma once
// One VAE branch of the decomposition network (paper §3.2, docs/model.md), e.g. the identity branch:
//   x [B, V, d] -> ChebConv d→128, 128→64, 64→64, 64→64 (LeakyReLU 0.1), ChebConv 64→c (LeakyReLU,
//   or tanh for the expression branch's c = 1) -> flatten [B, cV] -> hidden = Dense cV→300
//   mu = Dense 300→latent (LeakyReLU(hidden));  log sigma^2 = Dense 300→latent (sigmoid(hidden))
//   z = mu + exp(1/2 log sigma^2) eps           (eps given by the caller, or z = mu)
//   D(z) = tanh(Dense 300→dV (LeakyReLU(Dense latent→300 z)))  -> [B, V, d]
// Parameters: PREFIX.enc.cheb{i}.theta/.bias, PREFIX.enc.dense, PREFIX.enc.mu, PREFIX.enc.logvar,
// PREFIX.dec.dense0, PREFIX.dec.dense1 (.weight/.bias). "hidden" is the Dense 300 output before its
// activation: mu reads it through the LeakyReLU, log sigma^2 through the sigmoid (the spec's wording).
#include <memory>
#include <string>
#include <vector>

#include "layers/cheb_conv.hpp"
#include "layers/functional.hpp"
#include "layers/linear.hpp"

namespace mg::model {

using ag::Tensor;
using ag::Var;

struct BranchShape {
  int64_t V = 0, d = 9;          // vertices, feature dim
  std::vector<int> channels;     // encoder ChebConv widths before the bottleneck
  int bottleneck = 3;            // last ChebConv width
  bool bottleneck_tanh = false;  // expression branch: tanh after the last ChebConv
  int hidden = 300, latent = 50, K = 3;
};

template <typename T>
struct Encoded {
  Var<T> mu, logvar;  // [B, latent]
};

template <typename T>
class Branch {
 public:
  Branch() = default;
  Branch(nn::ParamStore<T>& store, const std::string& prefix, std::shared_ptr<const nn::ChebGraph<T>> graph,
         const BranchShape& s, ag::Rng& rng)
      : s_(s) {
    int64_t in = s.d;
    std::vector<int> widths = s.channels;
    widths.push_back(s.bottleneck);
    for (size_t i = 0; i < widths.size(); ++i) {
      convs_.emplace_back(store, prefix + ".enc.cheb" + std::to_string(i), graph, in, widths[i], s.K,
                          nn::BiasKind::PerChannel, rng);
      in = widths[i];
    }
    dense_ = nn::Linear<T>(store, prefix + ".enc.dense", s.bottleneck * s.V, s.hidden, rng);
    mu_ = nn::Linear<T>(store, prefix + ".enc.mu", s.hidden, s.latent, rng);
    logvar_ = nn::Linear<T>(store, prefix + ".enc.logvar", s.hidden, s.latent, rng);
    dec0_ = nn::Linear<T>(store, prefix + ".dec.dense0", s.latent, s.hidden, rng);
    dec1_ = nn::Linear<T>(store, prefix + ".dec.dense1", s.hidden, s.d * s.V, rng);
  }

  // E(x): the encoder, x [B, V, d].
  Encoded<T> encode(const Var<T>& x) const {
    Var<T> h = x;
    for (size_t i = 0; i < convs_.size(); ++i) {
      const bool last = i + 1 == convs_.size();
      h = convs_[i](h, last && s_.bottleneck_tanh ? nn::Activation::Tanh : nn::Activation::LeakyRelu);
    }
    Var<T> hidden = dense_(nn::flatten(h));
    return {mu_(nn::activate(hidden, nn::Activation::LeakyRelu)),
            logvar_(nn::activate(hidden, nn::Activation::Sigmoid))};
  }

  // z = mu + exp(1/2 log sigma^2) eps with eps [B, latent] a constant: the sample is a deterministic
  // function of the parameters (gradient checks, resumable training draw eps themselves).
  static Var<T> sample(const Encoded<T>& e, const Tensor<T>& eps) {
    return ag::add(e.mu, ag::mul(ag::exp(ag::scale(e.logvar, T(0.5))), ag::constant(eps)));
  }

  // D(z): z [B, latent] -> [B, V, d].
  Var<T> decode(const Var<T>& z) const {
    Var<T> h = nn::activate(dec0_(z), nn::Activation::LeakyRelu);
    return nn::unflatten(nn::activate(dec1_(h), nn::Activation::Tanh), s_.V, s_.d);
  }

  const BranchShape& shape() const { return s_; }

 private:
  BranchShape s_;
  std::vector<nn::ChebConv<T>> convs_;
  nn::Linear<T> dense_, mu_, logvar_, dec0_, dec1_;
};

}  // namespace mg::model
