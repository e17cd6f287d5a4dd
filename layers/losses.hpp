#pragma once
// The losses of the paper's eq. (3)-(6) over the engine's ops (docs/model.md, "Losses"): L1 (mean
// absolute error; ag::l1_loss also takes a per-channel scale) and the Gaussian KL term of the VAEs.
#include "autograd/autograd.hpp"

namespace mg::nn {

using ag::Tensor;
using ag::Var;

// mean |pred - target| (L_id, L_exp, L_rec, L_dis terms), any equal shapes.
template <typename T>
Var<T> l1(const Var<T>& pred, const Var<T>& target) {
  return ag::l1_loss(pred, target);
}

// KL(N(mu, sigma^2) || N(0, 1)) = -1/2 sum (1 + log sigma^2 - mu^2 - sigma^2), summed over the latent
// (last) dim, mean over the batch: the KL terms of the VAE branches (paper eq. 3-4). mu, logvar [B, latent].
template <typename T>
Var<T> gaussian_kl(const Var<T>& mu, const Var<T>& logvar) {
  return ag::kl_normal(mu, logvar);
}

}  // namespace mg::nn
