#pragma once
// The fusion network F (paper §3.3, eq. 4; docs/model.md): G_cat = concat(Ĝ_id, Ĝ_exp) [B, V, 2d] ->
// ChebConv 2d→256, 256→128 (LeakyReLU 0.1), three residual blocks x <- LeakyReLU(ChebConv 128→128 x) + x,
// ChebConv 128→64 (LeakyReLU), ChebConv 64→d (tanh); F(G_cat) = that + Ĝ_id + Ĝ_exp − Ḡ.
// DR offsets from the mean face add (n = n_id + n_exp − n̄ in normalised units, docs/model.md
// "Fusion output"), so the tanh learns only the residual of that composite, not a V × d constant;
// the authors' code (src/model.py) adds the same −Ḡ in every fusion loss and decode.
// Every ChebConv has a per-vertex bias (V × 1). Parameters: fusion.cheb{i}.theta/.bias in order.
#include <memory>
#include <string>
#include <vector>

#include "layers/cheb_conv.hpp"
#include "layers/functional.hpp"

namespace mg::model {

template <typename T>
class Fusion {
 public:
  Fusion() = default;
  // pre: widths before the residual blocks; residual blocks at pre.back(); post: widths after.
  Fusion(nn::ParamStore<T>& store, const std::string& prefix, std::shared_ptr<const nn::ChebGraph<T>> graph, int64_t d,
         const std::vector<int>& pre, int residual, const std::vector<int>& post, int K, ag::Rng& rng) {
    int64_t in = 2 * d;
    auto add = [&](int64_t out) {
      convs_.emplace_back(store, prefix + ".cheb" + std::to_string(convs_.size()), graph, in, out, K,
                          nn::BiasKind::PerVertex, rng);
      in = out;
    };
    for (int w : pre) add(w);
    residual_begin_ = convs_.size();
    for (int r = 0; r < residual; ++r) add(in);
    residual_end_ = convs_.size();
    for (int w : post) add(w);
    add(d);
  }

  // mean_face: Ḡ repeated to [B, V, d].
  Var<T> operator()(const Var<T>& G_id_hat, const Var<T>& G_exp_hat, const Tensor<T>& mean_face) const {
    Var<T> x = nn::concat_features(G_id_hat, G_exp_hat);  // G_cat
    for (size_t i = 0; i < convs_.size(); ++i) {
      const bool last = i + 1 == convs_.size();
      Var<T> fx = convs_[i](x, last ? nn::Activation::Tanh : nn::Activation::LeakyRelu);
      x = (i >= residual_begin_ && i < residual_end_) ? nn::residual(fx, x) : fx;
    }
    return ag::add(x, ag::sub(ag::add(G_id_hat, G_exp_hat), ag::constant(mean_face)));
  }

 private:
  std::vector<nn::ChebConv<T>> convs_;
  size_t residual_begin_ = 0, residual_end_ = 0;
};

}  // namespace mg::model
