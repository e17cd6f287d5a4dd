#pragma once
// Reductions to a scalar (sum, mean), the losses (L1, the Gaussian KL term of the paper's eq. 3; docs/model.md) and the
// reparameterised sample. Sums run in double over fixed blocks (parallel.hpp): the value does not
// depend on the thread count, and float and double agree to float rounding.
#include <cmath>

#include "autograd/ops_elementwise.hpp"
#include "autograd/rng.hpp"

namespace mg::ag {

namespace detail {
template <typename T>
Tensor<T> scalar(double v) {
  return Tensor<T>(Shape{}, T(v));
}
template <typename T>
int64_t nonempty(const char* op, const Var<T>& x) {
  if (x.value().numel() == 0) throw Error(msg(op, ": empty input of shape ", shape_str(x.shape())));
  return x.value().numel();
}
}  // namespace detail

// sum_i x_i -> [].  Backward: gx_i += gy.
template <typename T>
Var<T> sum(const Var<T>& x) {
  detail::check_defined("sum", x);
  const T* xp = x.value().data();
  double s = reduce_sum(x.value().numel(), [=](int64_t i) { return xp[i]; });
  return make_result("sum", detail::scalar<T>(s), {x}, [](Node<T>& n) {
    const T g = n.grad[0];
    T* gx = n.grad_in(0)->data();
    for_each_index(n.in(0).numel(), [=](int64_t i) { gx[i] += g; });
  });
}

// (1/n) sum_i x_i -> [].  Backward: gx_i += gy / n.
template <typename T>
Var<T> mean(const Var<T>& x) {
  detail::check_defined("mean", x);
  const int64_t count = detail::nonempty("mean", x);
  const T* xp = x.value().data();
  double s = reduce_sum(count, [=](int64_t i) { return xp[i]; });
  return make_result("mean", detail::scalar<T>(s / double(count)), {x}, [count](Node<T>& n) {
    const T g = T(double(n.grad[0]) / double(count));
    T* gx = n.grad_in(0)->data();
    for_each_index(count, [=](int64_t i) { gx[i] += g; });
  });
}

// mean_i |pred_i - target_i| * scale[i mod C] -> [], C = last dim (no scale: all 1).
// Backward: d/dpred_i = scale_c sign(pred_i - target_i) / n, d/dtarget_i = its negative.
template <typename T>
Var<T> l1_loss(const Var<T>& pred, const Var<T>& target, const Tensor<T>& scale) {
  detail::check_same_shape("l1_loss", pred, target);
  const int64_t count = detail::nonempty("l1_loss", pred);
  const int64_t C = pred.shape().empty() ? 1 : pred.shape().back();
  if (scale.numel() != 0 && scale.shape() != Shape{C})
    throw Error(msg("l1_loss: shapes ", shape_str(pred.shape()), " and scale ", shape_str(scale.shape()),
                    " do not match (scale [C] for pred [..., C])"));
  const T *p = pred.value().data(), *t = target.value().data();
  const T* w = scale.numel() ? scale.data() : nullptr;
  double s = reduce_sum(count, [=](int64_t i) {
    double d = std::abs(double(p[i]) - double(t[i]));
    return w ? d * double(w[i % C]) : d;
  });
  return make_result("l1_loss", detail::scalar<T>(s / double(count)), {pred, target}, [count, C, scale](Node<T>& n) {
    const T g = T(double(n.grad[0]) / double(count));
    const T *p = n.in(0).data(), *t = n.in(1).data();
    const T* w = scale.numel() ? scale.data() : nullptr;
    Tensor<T>*gp = n.grad_in(0), *gt = n.grad_in(1);
    for_each_index(count, [=](int64_t i) {
      T d = g * detail::sign(p[i] - t[i]) * (w ? w[i % C] : T(1));
      if (gp) (*gp)[i] += d;
      if (gt) (*gt)[i] -= d;
    });
  });
}
template <typename T>
Var<T> l1_loss(const Var<T>& pred, const Var<T>& target) {
  return l1_loss(pred, target, Tensor<T>());
}

// KL(N(mu, e^logvar) || N(0, 1)) = -1/2 sum_d (1 + logvar - mu^2 - e^logvar), summed over the
// last dim and averaged over the B leading (batch) indices -> [] (the VAE's L_KL, docs/model.md "Losses").
// Backward: d/dmu = mu / B, d/dlogvar = (e^logvar - 1) / (2B).
template <typename T>
Var<T> kl_normal(const Var<T>& mu, const Var<T>& logvar) {
  detail::check_same_shape("kl_normal", mu, logvar);
  const int64_t count = detail::nonempty("kl_normal", mu);
  if (mu.shape().empty()) throw Error("kl_normal: shapes [] and []: need at least one dim (the latent)");
  const int64_t batch = count / mu.shape().back();
  const T *m = mu.value().data(), *lv = logvar.value().data();
  double s = reduce_sum(count, [=](int64_t i) {
    double l = double(lv[i]), u = double(m[i]);
    return 1.0 + l - u * u - std::exp(l);
  });
  return make_result("kl_normal", detail::scalar<T>(-0.5 * s / double(batch)), {mu, logvar},
                     [count, batch](Node<T>& n) {
                       const T g = T(double(n.grad[0]) / double(batch));
                       const T *m = n.in(0).data(), *lv = n.in(1).data();
                       Tensor<T>*gm = n.grad_in(0), *gl = n.grad_in(1);
                       for_each_index(count, [=](int64_t i) {
                         if (gm) (*gm)[i] += g * m[i];
                         if (gl) (*gl)[i] += g * T(0.5) * (std::exp(lv[i]) - T(1));
                       });
                     });
}

// z = mu + exp(logvar / 2) * eps, eps ~ N(0, 1) drawn from `rng` in row-major order (the caller
// owns the generator, so a seed fixes the samples).  Backward: d/dmu = 1,
// d/dlogvar = eps exp(logvar / 2) / 2; the node keeps eps.
template <typename T>
Var<T> reparameterize(const Var<T>& mu, const Var<T>& logvar, Rng& rng) {
  detail::check_same_shape("reparameterize", mu, logvar);
  Tensor<T> eps = randn<T>(mu.shape(), rng);
  auto z = Tensor<T>::uninit(mu.shape());
  const T *m = mu.value().data(), *lv = logvar.value().data();
  T* zp = z.data();
  const T* ep = eps.data();
  for_each_index(z.numel(), [=](int64_t i) { zp[i] = m[i] + std::exp(lv[i] * T(0.5)) * ep[i]; });
  return make_result("reparameterize", std::move(z), {mu, logvar}, [eps](Node<T>& n) {
    const T *g = n.grad.data(), *lv = n.in(1).data(), *ep = eps.data();
    Tensor<T>*gm = n.grad_in(0), *gl = n.grad_in(1);
    for_each_index(n.value.numel(), [=](int64_t i) {
      if (gm) (*gm)[i] += g[i];
      if (gl) (*gl)[i] += g[i] * ep[i] * T(0.5) * std::exp(lv[i] * T(0.5));
    });
  });
}

}  // namespace mg::ag
