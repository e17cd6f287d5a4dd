#include "models/train/toy_regression.hpp"

#include <chrono>
#include <cmath>

#include "autograd/autograd.hpp"

namespace mg::model {
namespace {

using namespace mg::ag;
using V = Var<float>;

struct Mlp {
  std::vector<V> params;  // w1 [1,H], b1 [H], w2 [H,H], b2 [H], w3 [H,1], b3 [1]

  Mlp(int64_t hidden, Rng& rng) {
    auto layer = [&](int64_t in, int64_t out) {
      // Xavier/Glorot-normal: keeps tanh out of saturation at the start
      Tensor<float> w = randn<float>({in, out}, rng);
      const float s = float(std::sqrt(2.0 / double(in + out)));
      for (int64_t i = 0; i < w.numel(); ++i) w[i] *= s;
      params.push_back(parameter(std::move(w)));
      params.push_back(parameter(Tensor<float>({out})));
    };
    layer(1, hidden);
    layer(hidden, hidden);
    layer(hidden, 1);
  }
  V forward(const V& x) const {
    V h = tanh(add_bias(matmul(x, params[0]), params[1]));
    h = tanh(add_bias(matmul(h, params[2]), params[3]));
    return add_bias(matmul(h, params[4]), params[5]);
  }
  V mse(const Tensor<float>& x, const Tensor<float>& y) const {
    return mean(square(sub(forward(constant(x)), constant(y))));
  }
};

// Minimal Adam (Kingma & Ba 2015) for this demo only; the real optimiser lives in layers/.
struct Adam {
  double lr = 0.01, b1 = 0.9, b2 = 0.999, eps = 1e-8;
  int64_t t = 0;
  std::vector<Tensor<float>> m, v;

  void step(std::vector<V>& params) {
    if (m.empty())
      for (auto& p : params) {
        m.emplace_back(p.shape());
        v.emplace_back(p.shape());
      }
    ++t;
    const double c1 = 1 - std::pow(b1, double(t)), c2 = 1 - std::pow(b2, double(t));
    for (size_t k = 0; k < params.size(); ++k) {
      Tensor<float>&w = params[k].value(), &g = params[k].grad();
      for (int64_t i = 0; i < w.numel(); ++i) {
        m[k][i] = float(b1 * m[k][i] + (1 - b1) * g[i]);
        v[k][i] = float(b2 * v[k][i] + (1 - b2) * double(g[i]) * g[i]);
        w[i] -= float(lr * (m[k][i] / c1) / (std::sqrt(v[k][i] / c2) + eps));
      }
      g.zero();
    }
  }
};

double test_mse(const Mlp& net) {
  Tensor<float> x({201, 1}), y({201, 1});
  for (int64_t i = 0; i < 201; ++i) {
    x[i] = float(-1.0 + 0.01 * double(i));
    y[i] = float(std::sin(3.0 * double(x[i])));
  }
  NoGrad no_grad;
  return net.mse(x, y).value()[0];
}

}  // namespace

ToyResult train_toy(const ToyOptions& o, const std::function<void(int64_t, double)>& on_step) {
  if (o.steps < 1 || o.samples < 1 || o.hidden < 1)
    throw UsageError(
        msg("toy: steps, samples and hidden must be >= 1 (got ", o.steps, ", ", o.samples, ", ", o.hidden, ")"));
  const auto start = std::chrono::steady_clock::now();
  Rng rng(o.seed);
  Rng data_rng = rng.split(0), init_rng = rng.split(1);
  Tensor<float> x = rand_uniform<float>({o.samples, 1}, -1.f, 1.f, data_rng), y({o.samples, 1});
  for (int64_t i = 0; i < o.samples; ++i) y[i] = float(std::sin(3.0 * double(x[i])) + o.noise * data_rng.normal());

  Mlp net(o.hidden, init_rng);
  Adam adam;
  adam.lr = o.lr;
  ToyResult r;
  r.test_mse_untrained = test_mse(net);
  r.loss.reserve(size_t(o.steps));
  for (int64_t s = 0; s < o.steps; ++s) {
    V loss = net.mse(x, y);
    backward(loss);
    adam.step(net.params);
    r.loss.push_back(loss.value()[0]);
    if (on_step) on_step(s, r.loss.back());
  }
  {
    NoGrad no_grad;
    r.final_loss = net.mse(x, y).value()[0];
  }
  r.test_mse_trained = test_mse(net);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace mg::model
