// A custom op with its own backward, recorded on meshgrad's tape, and its gradient check against
// central finite differences in double (relative error <= 1e-6), as every op of the library has.
// The op: softplus(x) = log(1 + e^x), whose derivative is sigmoid(x).
#include <cmath>
#include <cstdio>

#include "autograd/autograd.hpp"
#include "autograd/gradcheck.hpp"

using namespace mg;

template <typename T>
ag::Var<T> softplus(const ag::Var<T>& x) {
  const ag::Tensor<T>& xv = x.value();
  auto y = ag::Tensor<T>::uninit(xv.shape());
  for (int64_t i = 0; i < xv.numel(); ++i) y[i] = std::log1p(std::exp(xv[i]));
  // Backward: dL/dx += dL/dy * sigmoid(x), into the input's gradient (fresh or already holding terms).
  return ag::make_result("softplus", std::move(y), {x}, [](ag::Node<T>& n) {
    const T *xp = n.in(0).data(), *g = n.grad.data();
    bool fresh = false;
    T* gx = n.grad_in_for_write(0, &fresh)->data();
    for (int64_t i = 0; i < n.value.numel(); ++i) {
      const T d = g[i] / (T(1) + std::exp(-xp[i]));
      gx[i] = fresh ? d : gx[i] + d;
    }
  });
}

int main() {
  ag::Rng rng(3);
  const auto x = ag::rand_uniform<double>({4, 5}, -3.0, 3.0, rng);
  const auto w = ag::rand_uniform<double>({4, 5}, -1.0, 1.0, rng);
  // A scalar that uses the op twice and mixes it with library ops, so that gradients accumulate.
  auto f = [&](const std::vector<ag::Var<double>>& in) {
    auto s = softplus(in[0]);
    return ag::sum(ag::add(ag::mul(s, ag::constant(w)), softplus(ag::scale(s, 0.5))));
  };
  const ag::GradCheckResult r = ag::gradcheck(f, {x});
  std::printf("softplus: %s\n", r.str().c_str());
  if (!(r.max_rel_error <= 1e-6)) {
    std::fprintf(stderr, "custom_op: gradient check failed\n");
    return 1;
  }
  return 0;
}
