#pragma once
// Ranjan et al.'s convolutional mesh autoencoder (COMA, ECCV 2018), the paper's MeshAE (§4.3.1,
// Table 1), on the mesh hierarchy of mesh/sampling.hpp (docs/model.md "COMA"):
//   encoder: for each level l = 0 .. n-1: ChebConv (K) d or F_(l-1) -> F_l on level l's graph, bias
//            per channel, ReLU, then down-sampling D_l to level l+1; flatten [B, V_n F_(n-1)] ->
//            Dense -> z [B, latent]
//   decoder: Dense latent -> V_n F_(n-1), ReLU; for l = n-1 .. 0: up-sampling U_l to level l,
//            ChebConv F_(l+1) or F_(n-1) -> F_l, bias per channel, ReLU; ChebConv F_0 -> d, no bias
// with F = coma_filters (16, 16, 16, 32 as in COMA). The input is vertex positions normalised per
// vertex by the training set's mean and standard deviation (FeatureSource).
// Parameters: PREFIX.enc.cheb{l}, PREFIX.enc.dense, PREFIX.dec.dense, PREFIX.dec.cheb{l}, PREFIX.dec.out.
#include <memory>
#include <string>
#include <vector>

#include "layers/cheb_conv.hpp"
#include "layers/functional.hpp"
#include "layers/linear.hpp"
#include "layers/pool.hpp"
#include "mesh/sampling.hpp"
#include "models/net/cheb_graph.hpp"

namespace mg::model {

using ag::Var;

// The hierarchy in the network's scalar type: each level's Chebyshev operator and the sampling
// matrices between levels. Built once per model from the hierarchy the run stores.
template <typename T>
struct ComaGraphs {
  std::vector<std::shared_ptr<const nn::ChebGraph<T>>> cheb;     // levels 0 .. n
  std::vector<std::shared_ptr<const nn::PoolMatrix<T>>> down, up;  // D_l, U_l, l = 0 .. n-1

  static std::shared_ptr<const ComaGraphs> from(const mesh::MeshHierarchy& h) {
    auto g = std::make_shared<ComaGraphs>();
    for (const mesh::MeshLevel& level : h.levels) g->cheb.push_back(make_cheb_graph<T>(int(level.V.rows()), level.F));
    for (size_t l = 0; l < h.down.size(); ++l) {
      g->down.push_back(std::make_shared<const nn::PoolMatrix<T>>(h.down[l].template cast<T>()));
      g->up.push_back(std::make_shared<const nn::PoolMatrix<T>>(h.up[l].template cast<T>()));
    }
    return g;
  }
  int levels() const { return int(down.size()); }
  int64_t vertices(int level) const { return cheb.at(size_t(level))->vertices(); }
};

template <typename T>
class Coma {
 public:
  Coma() = default;
  Coma(nn::ParamStore<T>& store, const std::string& prefix, std::shared_ptr<const ComaGraphs<T>> graphs, int64_t d,
       const std::vector<int>& filters, int64_t K, int64_t latent, ag::Rng& rng)
      : g_(std::move(graphs)), d_(d) {
    if (!g_) throw Error(msg(prefix, ": COMA needs the mesh hierarchy"));
    const int n = int(filters.size());
    if (g_->levels() != n)
      throw Error(msg(prefix, ": ", n, " COMA filter widths need a hierarchy of ", n, " down-samplings; it has ",
                      g_->levels()));
    int64_t in = d;
    for (int l = 0; l < n; ++l) {
      enc_.emplace_back(store, prefix + ".enc.cheb" + std::to_string(l), g_->cheb[size_t(l)], in, filters[size_t(l)],
                        K, nn::BiasKind::PerChannel, rng);
      in = filters[size_t(l)];
    }
    coarse_ = g_->vertices(n);
    width_ = in;
    enc_dense_ = nn::Linear<T>(store, prefix + ".enc.dense", coarse_ * width_, latent, rng);
    dec_dense_ = nn::Linear<T>(store, prefix + ".dec.dense", latent, coarse_ * width_, rng);
    dec_.resize(size_t(n));
    for (int l = n - 1; l >= 0; --l) {  // created coarse to fine, as the decoder runs
      dec_[size_t(l)] = nn::ChebConv<T>(store, prefix + ".dec.cheb" + std::to_string(l), g_->cheb[size_t(l)], in,
                                        filters[size_t(l)], K, nn::BiasKind::PerChannel, rng);
      in = filters[size_t(l)];
    }
    out_ = nn::ChebConv<T>(store, prefix + ".dec.out", g_->cheb[0], in, d, K, nn::BiasKind::None, rng);
  }

  // E(x): x [B, V, d] -> z [B, latent].
  Var<T> encode(const Var<T>& x) const {
    Var<T> h = x;
    for (size_t l = 0; l < enc_.size(); ++l) h = nn::pool(g_->down[l], enc_[l](h, nn::Activation::Relu));
    return enc_dense_(nn::flatten(h));
  }

  // D(z): z [B, latent] -> [B, V, d].
  Var<T> decode(const Var<T>& z) const {
    Var<T> h = nn::unflatten(nn::activate(dec_dense_(z), nn::Activation::Relu), coarse_, width_);
    for (size_t l = dec_.size(); l-- > 0;) h = dec_[l](nn::pool(g_->up[l], h), nn::Activation::Relu);
    return out_(h);
  }

  const ComaGraphs<T>& graphs() const { return *g_; }

 private:
  std::shared_ptr<const ComaGraphs<T>> g_;
  int64_t d_ = 3, coarse_ = 0, width_ = 0;
  std::vector<nn::ChebConv<T>> enc_, dec_;
  nn::Linear<T> enc_dense_, dec_dense_;
  nn::ChebConv<T> out_;
};

}  // namespace mg::model
