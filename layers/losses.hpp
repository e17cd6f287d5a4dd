#pragma once
// The losses of SPEC §5 over the engine's ops: L1 (mean absolute error), optionally in
// un-normalised units through a per-feature scale, and the Gaussian KL term of the VAEs.
#include "autograd/autograd.hpp"

namespace mg::nn {

using ag::Tensor;
using ag::Var;

// mean |pred - target| (L_id, L_exp, L_rec, L_dis terms), any equal shapes.
template <typename T>
Var<T> l1(const Var<T>& pred, const Var<T>& target) {
  return ag::l1_loss(pred, target);
}

// The same mean absolute error with feature i's difference multiplied by scale[i], where the
// features are the trailing dims of pred (e.g. scale [V, 9] for pred [B, V, 9]). With
// scale = (max - min) / 1.8 of the min-max normalisation (SPEC §3) it is the L1 in DR units.
template <typename T>
class ScaledL1 {
 public:
  ScaledL1() = default;
  explicit ScaledL1(Tensor<T> scale) : scale_(std::move(scale)) {
    if (scale_.numel() == 0) throw Error("ScaledL1: empty scale");
    scale_.reshape_inplace({scale_.numel()});
  }
  Var<T> operator()(const Var<T>& pred, const Var<T>& target) const {
    const int64_t n = scale_.numel();
    if (pred.value().numel() % n != 0 || pred.shape() != target.shape())
      throw Error(msg("ScaledL1: shapes ", ag::shape_str(pred.shape()), " and ", ag::shape_str(target.shape()),
                      " do not end in the ", n, " scaled features"));
    return ag::l1_loss(ag::reshape(pred, {-1, n}), ag::reshape(target, {-1, n}), scale_);
  }
  const Tensor<T>& scale() const { return scale_; }

 private:
  Tensor<T> scale_;
};

// KL(N(mu, sigma^2) || N(0, 1)) = -1/2 sum (1 + log sigma^2 - mu^2 - sigma^2), summed over the latent
// (last) dim, mean over the batch: the L_id_kld / L_exp_kld terms of SPEC §5. mu, logvar [B, latent].
template <typename T>
Var<T> gaussian_kl(const Var<T>& mu, const Var<T>& logvar) {
  return ag::kl_normal(mu, logvar);
}

}  // namespace mg::nn
