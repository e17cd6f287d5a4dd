#pragma once
// A small tanh MLP trained with plain SGD, for the engine tests (leaks, float vs double,
// determinism). The demo's own model lives in models/toy_regression.
#include <vector>

#include "autograd/autograd.hpp"

namespace mg::ag::test {

template <typename T>
struct Mlp {
  Var<T> w1, b1, w2, b2;  // [in, hidden], [hidden], [hidden, out], [out]

  Mlp(int in, int hidden, int out, uint64_t seed) {
    Rng r(seed);
    w1 = parameter(randn<T>({in, hidden}, r));
    b1 = parameter(Tensor<T>({hidden}));
    w2 = parameter(scaled(randn<T>({hidden, out}, r), T(0.3)));
    b2 = parameter(Tensor<T>({out}));
  }
  static Tensor<T> scaled(Tensor<T> t, T s) {
    for (int64_t i = 0; i < t.numel(); ++i) t[i] *= s;
    return t;
  }
  Var<T> forward(const Var<T>& x) const { return add_bias(matmul(tanh(add_bias(matmul(x, w1), b1)), w2), b2); }
  std::vector<Var<T>> params() const { return {w1, b1, w2, b2}; }

  // One step on mean |f(x) - y|^2; returns the loss before the update.
  T step(const Tensor<T>& x, const Tensor<T>& y, T lr) {
    auto loss = mean(square(sub(forward(constant(x)), constant(y))));
    backward(loss);
    for (auto p : params()) {
      Tensor<T>&v = p.value(), &g = p.grad();
      for (int64_t i = 0; i < v.numel(); ++i) v[i] -= lr * g[i];
      g.zero();
    }
    return loss.value()[0];
  }
};

// x uniform in [-1, 1], y = sin(3x): [n, 1] each.
template <typename T>
void toy_batch(int64_t n, uint64_t seed, Tensor<T>& x, Tensor<T>& y) {
  Rng r(seed);
  x = rand_uniform<T>({n, 1}, T(-1), T(1), r);
  y = Tensor<T>({n, 1});
  for (int64_t i = 0; i < n; ++i) y[i] = T(std::sin(3.0 * double(x[i])));
}

}  // namespace mg::ag::test
