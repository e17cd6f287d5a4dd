// Gradient checks (double) for Linear, every activation, both losses, the functional pieces, and
// a small encoder-shaped stack ChebConv -> flatten -> Linear -> tanh.
#include <doctest/doctest.h>

#include "graph_fixture.hpp"
#include "layers/cheb_conv.hpp"
#include "layers/functional.hpp"
#include "layers/linear.hpp"
#include "layers/losses.hpp"
#include "param_check.hpp"

using namespace mg;
using ag::Tensor;
using ag::Var;

TEST_CASE("layers: Linear module gradients (2-D and 3-D input), with and without bias") {
  for (bool bias : {true, false}) {
    CAPTURE(bias);
    nn::ParamStore<double> store;
    ag::Rng rng(1);
    nn::Linear<double> lin(store, "dense", 5, 3, rng, bias);
    store.values()[store.arena_size() - 1] = 0.3;  // arbitrary, so bias != 0 matters
    Var<double> x2 = ag::constant(ag::randn<double>({4, 5}, rng));
    Var<double> x3 = ag::constant(ag::randn<double>({2, 3, 5}, rng));
    CHECK(lin(x2).shape() == ag::Shape{4, 3});
    CHECK(lin(x3).shape() == ag::Shape{2, 3, 3});
    CHECK(test::param_gradcheck(store, [&] { return test::weighted_sum(lin(x2), 2); }) <= 1e-6);
    CHECK(test::param_gradcheck(store, [&] { return test::weighted_sum(lin(x3), 3); }) <= 1e-6);
    // And with respect to the input.
    auto r = ag::gradcheck([&](const std::vector<Var<double>>& in) { return test::weighted_sum(lin(in[0]), 4); },
                           {ag::randn<double>({2, 5}, rng)});
    CHECK(r.max_rel_error <= 1e-6);
  }
  nn::ParamStore<double> store;
  ag::Rng rng(2);
  nn::Linear<double> lin(store, "dense", 5, 3, rng);
  CHECK_THROWS_WITH_AS(lin(ag::constant(Tensor<double>({2, 4}))), doctest::Contains("does not end in 5 features"),
                       mg::Error);
}

TEST_CASE("layers: every activation has correct gradients (inputs kept away from the LeakyReLU kink)") {
  for (nn::Activation a :
       {nn::Activation::LeakyRelu, nn::Activation::Tanh, nn::Activation::Sigmoid, nn::Activation::None}) {
    CAPTURE(int(a));
    ag::Rng rng(uint64_t(a) + 3);
    Tensor<double> x = ag::randn<double>({3, 4}, rng);
    for (int64_t i = 0; i < x.numel(); ++i) x[i] += x[i] >= 0 ? 0.1 : -0.1;
    auto r = ag::gradcheck(
        [&](const std::vector<Var<double>>& in) { return test::weighted_sum(nn::activate(in[0], a), 7); }, {x});
    INFO(r.str());
    CHECK(r.max_rel_error <= 1e-6);
  }
  // LeakyReLU uses the paper's slope 0.1 (docs/model.md).
  Var<double> y = nn::activate(ag::constant(Tensor<double>::from({2}, {-2.0, 3.0})), nn::Activation::LeakyRelu);
  CHECK(y.value()[0] == doctest::Approx(-0.2));
  CHECK(y.value()[1] == 3.0);
}

TEST_CASE("layers: L1 and the Gaussian KL: values and gradients") {
  ag::Rng rng(11);
  Tensor<double> pred = ag::randn<double>({2, 3, 4}, rng), target = pred.clone();
  for (int64_t i = 0; i < target.numel(); ++i) target[i] += (i % 2 ? 0.5 : -0.7) + 0.01 * double(i);
  double want = 0;
  for (int64_t i = 0; i < pred.numel(); ++i) want += std::abs(pred[i] - target[i]);
  CHECK(nn::l1(ag::constant(pred), ag::constant(target)).value()[0] == doctest::Approx(want / 24.0).epsilon(1e-12));
  auto r1 = ag::gradcheck([&](const std::vector<Var<double>>& in) { return nn::l1(in[0], in[1]); }, {pred, target});
  CHECK(r1.max_rel_error <= 1e-6);

  Tensor<double> mu = ag::randn<double>({3, 5}, rng), logvar = ag::randn<double>({3, 5}, rng);
  double kl = 0;
  for (int64_t i = 0; i < mu.numel(); ++i) kl += -0.5 * (1 + logvar[i] - mu[i] * mu[i] - std::exp(logvar[i]));
  CHECK(nn::gaussian_kl(ag::constant(mu), ag::constant(logvar)).value()[0] == doctest::Approx(kl / 3.0).epsilon(1e-12));
  auto r3 =
      ag::gradcheck([&](const std::vector<Var<double>>& in) { return nn::gaussian_kl(in[0], in[1]); }, {mu, logvar});
  CHECK(r3.max_rel_error <= 1e-6);
}

TEST_CASE("layers: flatten/unflatten, residual and concat_features have correct gradients") {
  ag::Rng rng(5);
  Tensor<double> a = ag::randn<double>({2, 3, 2}, rng), b = ag::randn<double>({2, 3, 4}, rng);
  auto r = ag::gradcheck(
      [&](const std::vector<Var<double>>& in) {
        Var<double> c = nn::concat_features(in[0], in[1]);  // [2, 3, 6]
        Var<double> f = nn::unflatten(nn::flatten(c), 3, 6);
        return test::weighted_sum(nn::residual(f, c), 8);
      },
      {a, b});
  CHECK(r.max_rel_error <= 1e-6);
  CHECK_THROWS_WITH_AS(nn::unflatten(ag::constant(Tensor<double>({2, 10})), 3, 3), doctest::Contains("is not [B, 9]"),
                       mg::Error);
}

TEST_CASE("layers: encoder-shaped stack ChebConv -> flatten -> Linear -> tanh has correct gradients") {
  auto g = std::make_shared<const nn::ChebGraph<double>>(test::small_mesh_graph(9, 5, 23));
  nn::ParamStore<double> store;
  ag::Rng rng(4);
  nn::ChebConv<double> conv(store, "enc.cheb0", g, 3, 2, 3, nn::BiasKind::PerChannel, rng);
  nn::Linear<double> dense(store, "enc.dense", 9 * 2, 4, rng);
  auto encoder = [&](const Var<double>& x) {
    return nn::activate(dense(nn::flatten(nn::activate(conv(x), nn::Activation::Tanh))), nn::Activation::Tanh);
  };
  Tensor<double> x = ag::randn<double>({3, 9, 3}, rng);
  CHECK(encoder(ag::constant(x)).shape() == ag::Shape{3, 4});
  CHECK(test::param_gradcheck(store, [&] { return test::weighted_sum(encoder(ag::constant(x)), 1); }) <= 1e-6);
  auto r =
      ag::gradcheck([&](const std::vector<Var<double>>& in) { return test::weighted_sum(encoder(in[0]), 1); }, {x});
  CHECK(r.max_rel_error <= 1e-6);
}
