#pragma once
// Gradient checking by central differences, in double.
//
// For every element x_j of every input: numeric n_j = (f(x + eps e_j) - f(x - eps e_j)) / (2 eps),
// analytic a_j from one backward(). The reported error is the worst over all elements of
//     rel_j = |a_j - n_j| / max(1, |a_j|, |n_j|)
// i.e. a relative error for gradients larger than 1 and an absolute one below (so that a gradient
// that should be 0 does not divide by ~0). With eps = 1e-6 the difference quotient itself is exact
// to ~1e-9 for smooth f of moderate size, so 1e-6 is a meaningful bar.
// f must be deterministic: if it samples (reparameterize), build its Rng inside f from a fixed seed.
#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "autograd/tape.hpp"

namespace mg::ag {

struct GradCheckResult {
  double max_rel_error = 0;
  int input = -1;      // where the worst error is: input number ...
  int64_t index = -1;  // ... and flat element index
  double analytic = 0, numeric = 0;
  std::string str() const {
    return msg("max rel error ", max_rel_error, " at input ", input, " element ", index, " (analytic ", analytic,
               ", numeric ", numeric, ")");
  }
};

inline GradCheckResult gradcheck(std::function<Var<double>(const std::vector<Var<double>>&)> f,
                                 const std::vector<Tensor<double>>& inputs, double eps = 1e-6) {
  std::vector<Var<double>> params;
  for (auto& x : inputs) params.push_back(parameter(x.clone()));
  Var<double> loss = f(params);
  if (!loss.defined() || loss.value().numel() != 1) throw Error("gradcheck: f must return a scalar Var");
  backward(loss);
  GradCheckResult r;
  NoGrad no_grad;  // the perturbed evaluations record nothing
  for (size_t k = 0; k < params.size(); ++k) {
    Tensor<double>& x = params[k].value();
    const Tensor<double>& g = params[k].grad();
    for (int64_t j = 0; j < x.numel(); ++j) {
      const double saved = x[j];
      x[j] = saved + eps;
      const double fp = f(params).value()[0];
      x[j] = saved - eps;
      const double fm = f(params).value()[0];
      x[j] = saved;
      const double numeric = (fp - fm) / (2 * eps), analytic = g[j];
      const double rel = std::abs(analytic - numeric) / std::max({1.0, std::abs(analytic), std::abs(numeric)});
      if (!(rel <= r.max_rel_error) || r.input < 0) r = {rel, int(k), j, analytic, numeric};
    }
  }
  return r;
}

}  // namespace mg::ag
