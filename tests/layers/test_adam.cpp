// Adam against hand-computed steps, parameter groups, weight decay, and the step-decay schedule.
#include <doctest/doctest.h>

#include <cmath>

#include "layers/adam.hpp"

using namespace mg;
using ag::Tensor;
using ag::Var;

namespace {

// f(a, b) = 1/2 (3 a^2 + 0.5 b^2); grad = (3a, 0.5b).
Var<double> quadratic(nn::ParamStore<double>& s) {
  Var<double> a = s.var("q.a"), b = s.var("q.b");
  return ag::scale(ag::add(ag::scale(ag::sum(ag::square(a)), 3.0), ag::scale(ag::sum(ag::square(b)), 0.5)), 0.5);
}

}  // namespace

TEST_CASE("adam: reproduces hand-computed steps on a 2-parameter quadratic") {
  nn::ParamStore<double> store;
  store.add("q.a", Tensor<double>::from({1}, {1.0}));
  store.add("q.b", Tensor<double>::from({1}, {-2.0}));
  nn::AdamConfig cfg;
  cfg.lr = 0.1;
  nn::Adam<double> adam(store, cfg);

  // Step 1 in closed form: m_hat = g, v_hat = g^2, so p1 = p0 - lr g / (|g| + eps).
  store.zero_grad();
  ag::backward(quadratic(store));
  CHECK(store.var("q.a").grad()[0] == 3.0);
  CHECK(store.var("q.b").grad()[0] == -1.0);
  adam.step();
  CHECK(store.var("q.a").value()[0] == doctest::Approx(1.0 - 0.1 * 3.0 / (3.0 + 1e-8)).epsilon(1e-14));
  CHECK(store.var("q.b").value()[0] == doctest::Approx(-2.0 + 0.1 * 1.0 / (1.0 + 1e-8)).epsilon(1e-14));

  // Steps 2..5 against the textbook recursion written out by hand.
  double p[2] = {1.0 - 0.1 * 3.0 / (3.0 + 1e-8), -2.0 + 0.1 / (1.0 + 1e-8)};
  double m[2] = {0.1 * 3.0, 0.1 * -1.0}, v[2] = {0.001 * 9.0, 0.001 * 1.0};
  const double c[2] = {3.0, 0.5};
  for (int t = 2; t <= 5; ++t) {
    store.zero_grad();
    ag::backward(quadratic(store));
    adam.step();
    for (int i = 0; i < 2; ++i) {
      double g = c[i] * p[i];
      m[i] = 0.9 * m[i] + 0.1 * g;
      v[i] = 0.999 * v[i] + 0.001 * g * g;
      double mh = m[i] / (1 - std::pow(0.9, t)), vh = v[i] / (1 - std::pow(0.999, t));
      p[i] -= 0.1 * mh / (std::sqrt(vh) + 1e-8);
    }
    CHECK(store.var("q.a").value()[0] == doctest::Approx(p[0]).epsilon(1e-12));
    CHECK(store.var("q.b").value()[0] == doctest::Approx(p[1]).epsilon(1e-12));
  }
  CHECK(adam.steps() == std::vector<int64_t>{5, 5});
  CHECK(adam.m()[store.entries()[0].offset] == doctest::Approx(m[0]).epsilon(1e-12));
  CHECK(adam.v()[store.entries()[1].offset] == doctest::Approx(v[1]).epsilon(1e-12));
}

TEST_CASE("adam: frozen groups are neither updated nor counted, weight decay adds wd * p to the gradient") {
  nn::ParamStore<double> store;
  store.add("q.a", Tensor<double>::from({1}, {1.0}));
  store.add("q.b", Tensor<double>::from({1}, {-2.0}));
  nn::AdamConfig cfg;
  cfg.lr = 0.1;
  cfg.weight_decay = 0.5;
  nn::Adam<double> adam(store, cfg);
  CHECK(adam.set_trainable("q.b", false) == 1);
  store.zero_grad();
  ag::backward(quadratic(store));
  adam.step();
  CHECK(store.var("q.b").value()[0] == -2.0);
  CHECK(adam.steps() == std::vector<int64_t>{1, 0});
  // a: g = 3 * 1 + 0.5 * 1 = 3.5, first step is lr * sign(g).
  CHECK(store.var("q.a").value()[0] == doctest::Approx(1.0 - 0.1 * 3.5 / (3.5 + 1e-8)).epsilon(1e-14));
  adam.set_trainable("q.", true);
  store.zero_grad();
  ag::backward(quadratic(store));
  adam.step();
  CHECK(adam.steps() == std::vector<int64_t>{2, 1});
  // b's first step: g = 0.5 * -2 + 0.5 * -2 = -2 -> +lr.
  CHECK(store.var("q.b").value()[0] == doctest::Approx(-2.0 + 0.1 * 2.0 / (2.0 + 1e-8)).epsilon(1e-14));
  CHECK_THROWS_WITH_AS(adam.set_trainable("exp.", false), doctest::Contains("no parameter name starts with 'exp.'"),
                       mg::Error);
}

TEST_CASE("adam: step-decay schedule gives lr x gamma every N epochs (paper: 1e-4, 0.6, 10)") {
  nn::StepDecay s;  // defaults are the paper's
  CHECK(s.lr(0) == 1e-4);
  CHECK(s.lr(9) == 1e-4);
  CHECK(s.lr(10) == doctest::Approx(6e-5).epsilon(1e-14));
  CHECK(s.lr(19) == doctest::Approx(6e-5).epsilon(1e-14));
  CHECK(s.lr(20) == doctest::Approx(3.6e-5).epsilon(1e-14));
  CHECK(s.lr(30) == doctest::Approx(2.16e-5).epsilon(1e-14));
  CHECK(s.lr(49) == doctest::Approx(1e-4 * 0.6 * 0.6 * 0.6 * 0.6).epsilon(1e-14));
  nn::StepDecay t{0.01, 0.5, 3};
  for (int64_t e = 0; e < 12; ++e)
    CHECK(t.lr(e) == doctest::Approx(0.01 * std::pow(0.5, double(e / 3))).epsilon(1e-15));
  CHECK_THROWS_AS(s.lr(-1), mg::Error);
}

TEST_CASE("param store: one arena, aligned views, duplicate names and late additions refused") {
  nn::ParamStore<float> store;
  auto p1 = store.add("m.w", Tensor<float>({3, 5}, 1.f));
  auto p2 = store.add("m.b", Tensor<float>({5}, 2.f));
  CHECK_THROWS_WITH_AS(store.add("m.w", Tensor<float>({1})), doctest::Contains("declared twice"), mg::Error);
  CHECK(p1.var().value().is_view());
  CHECK(p1.var().value().data() == store.values());
  CHECK(p2.var().value().data() == store.values() + 16);  // 15 floats rounded up to 64 bytes
  CHECK(reinterpret_cast<uintptr_t>(p2.var().value().data()) % 64 == 0);
  CHECK(p2.var().grad().data() == store.grads() + 16);
  CHECK(store.values()[16] == 2.f);
  CHECK(store.num_parameters() == 20);
  CHECK_THROWS_WITH_AS(store.add("m.c", Tensor<float>({1})), doctest::Contains("already allocated"), mg::Error);
  CHECK_THROWS_WITH_AS(store.var("m.zz"), doctest::Contains("no parameter named 'm.zz'"), mg::Error);
}

TEST_CASE("adam: weight decay per parameter group decays only that group") {
  nn::ParamStore<double> store;
  store.add("id.w", Tensor<double>::from({2}, {1.0, -1.0}));
  store.add("exp.w", Tensor<double>::from({2}, {1.0, -1.0}));
  nn::AdamConfig cfg;
  cfg.lr = 0.1;
  nn::Adam<double> adam(store, cfg);
  CHECK(adam.set_weight_decay("id.", 0.5) == 1);
  CHECK(adam.weight_decay(0) == 0.5);
  CHECK(adam.weight_decay(1) == 0.0);
  store.zero_grad();  // no loss gradient: only the decay moves a parameter
  adam.step();
  // id.w: g = 0.5 p, the first step is lr * sign(p); exp.w stays where it is.
  CHECK(store.var("id.w").value()[0] == doctest::Approx(1.0 - 0.1 * 0.5 / (0.5 + 1e-8)).epsilon(1e-14));
  CHECK(store.var("id.w").value()[1] == doctest::Approx(-1.0 + 0.1 * 0.5 / (0.5 + 1e-8)).epsilon(1e-14));
  CHECK(store.var("exp.w").value()[0] == 1.0);
  CHECK(store.var("exp.w").value()[1] == -1.0);
  CHECK_THROWS_WITH_AS(adam.set_weight_decay("fusion.", 1e-5),
                       doctest::Contains("no parameter name starts with 'fusion.'"), mg::Error);
}
