#pragma once
// Finite-difference check of the gradients a loss leaves in a ParamStore's grad arena (for modules,
// whose parameters live in the store and so cannot be handed to ag::gradcheck). Same central
// differences and error formula as ag::gradcheck: |a - n| / max(1, |a|, |n|).
#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

#include "layers/param_store.hpp"

namespace mg::test {

inline double param_gradcheck(nn::ParamStore<double>& store, const std::function<ag::Var<double>()>& loss,
                              double eps = 1e-6) {
  store.zero_grad();
  ag::backward(loss());
  const int64_t n = store.arena_size();
  std::vector<double> analytic(store.grads(), store.grads() + n);
  ag::NoGrad no_grad;
  double worst = 0;
  double* p = store.values();
  for (auto& e : store.entries())
    for (int64_t j = e.offset; j < e.offset + e.numel; ++j) {
      const double saved = p[j];
      p[j] = saved + eps;
      const double fp = loss().value()[0];
      p[j] = saved - eps;
      const double fm = loss().value()[0];
      p[j] = saved;
      const double num = (fp - fm) / (2 * eps), a = analytic[size_t(j)];
      worst = std::max(worst, std::abs(a - num) / std::max({1.0, std::abs(a), std::abs(num)}));
    }
  return worst;
}

// A fixed random weighting so that sum(w * y) has a non-trivial gradient for every element of y.
template <typename T>
ag::Var<T> weighted_sum(const ag::Var<T>& y, uint64_t seed) {
  ag::Rng rng(seed);
  return ag::sum(ag::mul(y, ag::constant(ag::rand_uniform<T>(y.shape(), T(-1), T(1), rng))));
}

}  // namespace mg::test
