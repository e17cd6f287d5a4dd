// The tape itself: accumulation, no-grad, errors, custom ops, memory, persistence of leaf grads,
// float vs double, determinism.
#include <doctest/doctest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autograd/autograd.hpp"
#include "mlp_fixture.hpp"

using namespace mg::ag;

TEST_CASE("engine: a value used twice receives the sum of both gradients") {
  auto x = parameter(Tensor<double>::from({3}, {0.5, -1.0, 2.0}));
  backward(sum(add(x, x)));  // d/dx (x + x) = 2
  for (int64_t i = 0; i < 3; ++i) CHECK(x.grad()[i] == 2.0);
  x.zero_grad();
  backward(sum(mul(x, x)));  // d/dx x*x = 2x: both operands are x
  for (int64_t i = 0; i < 3; ++i) CHECK(x.grad()[i] == doctest::Approx(2 * x.value()[i]));
  x.zero_grad();
  // through two different paths: y = tanh(x) + x^2, dy/dx = 1 - tanh^2 + 2x
  auto t = tanh(x);
  backward(sum(add(t, square(x))));
  for (int64_t i = 0; i < 3; ++i) {
    double v = x.value()[i], th = std::tanh(v);
    CHECK(x.grad()[i] == doctest::Approx(1 - th * th + 2 * v));
  }
}

TEST_CASE("engine: an intermediate used twice gets both terms when its grad is first written, not added") {
  // h = tanh(x) is an op result: its grad does not exist until the first consumer's backward writes it
  // (grad_in_for_write), and the second use must then add to it.
  auto x = parameter(Tensor<double>::from({4}, {0.5, -1.0, 2.0, 0.0}));
  auto h = tanh(x);
  backward(sum(mul(h, h)));  // d/dx tanh^2 = 2 tanh (1 - tanh^2): both operands of one op
  for (int64_t i = 0; i < 4; ++i) {
    double th = std::tanh(x.value()[i]);
    CHECK(x.grad()[i] == doctest::Approx(2 * th * (1 - th * th)));
  }
  x.zero_grad();
  auto h2 = tanh(x);
  backward(sum(add(mul(h2, constant(Tensor<double>({4}, 3.0))), exp(h2))));  // two consumers: 3 + e^h
  for (int64_t i = 0; i < 4; ++i) {
    double th = std::tanh(x.value()[i]);
    CHECK(x.grad()[i] == doctest::Approx((3 + std::exp(th)) * (1 - th * th)));
  }
}

TEST_CASE("engine: no-grad mode records nothing and its results need no grad") {
  auto x = parameter(Tensor<float>({2, 2}, 1.f));
  {
    NoGrad ng;
    CHECK_FALSE(grad_enabled());
    auto y = sum(tanh(matmul(x, x)));
    CHECK(tape_size<float>() == 0);
    CHECK_FALSE(y.requires_grad());
    CHECK(y.value()[0] == doctest::Approx(4 * std::tanh(2.f)));
    CHECK_THROWS_WITH_AS(backward(y), doctest::Contains("does not depend on any parameter"), mg::Error);
  }
  CHECK(grad_enabled());
  auto y = sum(x);
  CHECK(tape_size<float>() == 1);
  CHECK(y.requires_grad());
  clear_tape<float>();
  CHECK(tape_size<float>() == 0);
  // constants alone record nothing either
  auto c = constant(Tensor<float>({3}, 2.f));
  auto d = exp(c);
  CHECK(tape_size<float>() == 0);
  CHECK_FALSE(d.requires_grad());
}

TEST_CASE("engine: shape mismatch errors name the op and both shapes") {
  auto a = parameter(Tensor<float>({2, 3})), b = parameter(Tensor<float>({3, 2}));
  auto c = parameter(Tensor<float>({2, 4, 3})), d = parameter(Tensor<float>({4}));
  auto expect = [](auto fn, const char* op, const char* s1, const char* s2) {
    try {
      fn();
      FAIL("no throw from ", op);
    } catch (const mg::Error& e) {
      std::string m = e.what();
      INFO(m);
      CHECK(m.rfind(op, 0) == 0);
      CHECK(m.find(s1) != std::string::npos);
      CHECK(m.find(s2) != std::string::npos);
    }
  };
  expect([&] { add(a, b); }, "add", "[2, 3]", "[3, 2]");
  expect([&] { sub(a, b); }, "sub", "[2, 3]", "[3, 2]");
  expect([&] { mul(a, b); }, "mul", "[2, 3]", "[3, 2]");
  expect([&] { matmul(a, a); }, "matmul", "[2, 3]", "[2, 3]");
  expect([&] { matmul(c, b); }, "matmul", "[2, 4, 3]", "[3, 2]");
  expect([&] { bmm(c, c); }, "bmm", "[2, 4, 3]", "[2, 4, 3]");
  expect([&] { bmm(c, a); }, "bmm", "[2, 4, 3]", "[2, 3]");
  expect([&] { add_bias(a, d); }, "add_bias", "[2, 3]", "[4]");
  expect([&] { concat<float>({a, b}, 0); }, "concat", "[2, 3]", "[3, 2]");
  expect([&] { reshape(a, {4, 2}); }, "reshape", "[2, 3]", "[4, 2]");
  expect([&] { l1_loss(a, b); }, "l1_loss", "[2, 3]", "[3, 2]");
  expect([&] { l1_loss(a, a, Tensor<float>({2})); }, "l1_loss", "[2, 3]", "[2]");
  expect([&] { kl_normal(a, b); }, "kl_normal", "[2, 3]", "[3, 2]");
  Rng r(1);
  expect([&] { reparameterize(a, b, r); }, "reparameterize", "[2, 3]", "[3, 2]");
  expect([&] { slice(a, 1, 2, 2); }, "slice", "[2, 3]", "[2, 4)");
  clear_tape<float>();
  CHECK_THROWS_AS(Tensor<float>::from({2, 2}, {1.f, 2.f}), mg::Error);
  CHECK_THROWS_AS(Tensor<float>({1, 1, 1, 1, 1}), mg::Error);
  CHECK_THROWS_AS(parameter(Tensor<float>({2}), Tensor<float>({3})), mg::Error);
  CHECK_THROWS_AS(backward(add(a, a)), mg::Error);  // not a scalar
  clear_tape<float>();
}

TEST_CASE("engine: a custom op through record()") {
  // y = x^3 with its own backward; constant inputs get nullptr grads
  auto cube = [](const Var<double>& x, const Var<double>& k) {
    Tensor<double> y = x.value().clone();
    for (int64_t i = 0; i < y.numel(); ++i) y[i] = y[i] * y[i] * y[i] * k.value()[0];
    Tensor<double> xv = x.value();  // captured by value: the backward owns what it needs
    double kv = k.value()[0];
    return record<double>("cube", std::move(y), {x, k},
                          [xv, kv](const Tensor<double>& g, const std::vector<Tensor<double>*>& gin) {
                            REQUIRE(gin.size() == 2);
                            CHECK(gin[1] == nullptr);
                            for (int64_t i = 0; i < g.numel(); ++i) (*gin[0])[i] += g[i] * 3 * kv * xv[i] * xv[i];
                          });
  };
  auto k = constant(Tensor<double>({}, 2.0));
  Rng r(5);
  auto res =
      gradcheck([&](const std::vector<Var<double>>& v) { return sum(cube(v[0], k)); }, {randn<double>({2, 3}, r)});
  INFO(res.str());
  CHECK(res.max_rel_error <= 1e-6);
  auto x = parameter(Tensor<double>::from({2}, {1.0, -2.0}));
  auto y = cube(x, k);
  CHECK(std::string(y.op_name()) == "cube");
  backward(sum(y));
  CHECK(x.grad()[0] == doctest::Approx(6.0));
  CHECK(x.grad()[1] == doctest::Approx(24.0));
}

TEST_CASE("engine: an op without a backward throws naming the op, and the tape is cleared") {
  auto x = parameter(Tensor<float>({3}, 1.f));
  auto y = record<float>("argmax_like", Tensor<float>({3}), {x}, nullptr);
  auto loss = sum(y);
  CHECK_THROWS_WITH_AS(backward(loss), doctest::Contains("argmax_like"), mg::Error);
  CHECK(tape_size<float>() == 0);
  // an op without backward that the loss does not reach is harmless
  record<float>("unused", Tensor<float>({3}), {x}, nullptr);
  backward(sum(square(x)));
  CHECK(x.grad()[0] == 2.f);
}

TEST_CASE("engine: backward twice on one loss is an error, not a silent zero") {
  auto x = parameter(Tensor<float>({2}, 1.f));
  auto loss = sum(square(x));
  backward(loss);
  CHECK_THROWS_WITH_AS(backward(loss), doctest::Contains("no longer on the tape"), mg::Error);
}

TEST_CASE("engine: the tape is cleared after backward, 1000 train steps do not grow memory") {
  clear_tape<float>();
  test::Mlp<float> net(1, 16, 1, 7);
  Tensor<float> x, y;
  test::toy_batch<float>(16, 3, x, y);
  float first = net.step(x, y, 0.05f);
  const size_t live = live_nodes();
  CHECK(tape_size<float>() == 0);
  float last = first;
  for (int s = 1; s < 1000; ++s) {
    last = net.step(x, y, 0.05f);
    if (tape_size<float>() != 0 || live_nodes() != live) {
      FAIL("step ", s, ": tape ", tape_size<float>(), " live ", live_nodes(), " (expected 0 and ", live, ")");
    }
  }
  CHECK(live == 4);  // just the parameters
  CHECK(last < first);
  {
    // an evaluation forward that is never backpropagated: clear_tape() releases it
    auto out = net.forward(constant(x));
    CHECK(tape_size<float>() > 0);
    clear_tape<float>();
  }
  CHECK(live_nodes() == live);
}

TEST_CASE("engine: backward frees each node's value and grad once its closure has run") {
  clear_tape<double>();
  auto x = parameter(Tensor<double>({1000}, 0.5));
  // The first op's backward runs last; by then the 20 later nodes must be gone (not held by anyone).
  size_t live_at_first = 0;
  auto first = record<double>("probe", x.value().clone(), {x},
                              [&live_at_first](const Tensor<double>& g, const std::vector<Tensor<double>*>& gin) {
                                live_at_first = live_nodes();
                                for (int64_t i = 0; i < g.numel(); ++i) (*gin[0])[i] += g[i];
                              });
  const size_t live_before_chain = live_nodes();  // x and the probe (and whatever other tests hold)
  Var<double> h = first;
  for (int i = 0; i < 20; ++i) h = tanh(h);
  Var<double> kept = h;  // a handle the caller keeps: that node must survive, value and grad
  auto loss = sum(h);
  h = Var<double>();
  CHECK(live_nodes() == live_before_chain + 21);
  backward(loss);
  // At the probe's backward: x, the probe itself, the kept node and the loss (held here) remain.
  CHECK(live_at_first == live_before_chain + 2);
  CHECK(kept.value().numel() == 1000);
  CHECK(kept.grad()[0] == 1.0);
  double expect = 1.0;
  double v = 0.5;
  std::vector<double> vals;
  for (int i = 0; i < 20; ++i) vals.push_back(v = std::tanh(v));
  for (int i = 19; i >= 0; --i) expect *= 1 - vals[size_t(i)] * vals[size_t(i)];
  CHECK(x.grad()[0] == doctest::Approx(expect));
}

TEST_CASE("engine: parameters' grads accumulate across backward calls until zeroed") {
  auto w = parameter(Tensor<float>::from({2}, {1.f, 3.f}));
  backward(sum(mul(w, w)));
  CHECK(w.grad()[1] == 6.f);
  backward(sum(mul(w, w)));
  CHECK(w.grad()[1] == 12.f);
  CHECK(w.grad()[0] == 4.f);
  w.grad().zero();
  backward(sum(w));
  CHECK(w.grad()[0] == 1.f);
  CHECK(w.grad()[1] == 1.f);
  // grads living in an arena (views) receive the same accumulation
  std::vector<float> value{2.f, 5.f}, grad{10.f, 20.f};
  auto p = parameter(Tensor<float>::view(value.data(), {2}), Tensor<float>::view(grad.data(), {2}));
  backward(sum(square(p)));
  CHECK(grad[0] == 14.f);
  CHECK(grad[1] == 30.f);
  p.value()[0] = 0.f;  // an optimiser writing through the handle reaches the arena
  CHECK(value[0] == 0.f);
}

TEST_CASE("engine: float and double give the same results to float rounding") {
  test::Mlp<double> nd(2, 8, 3, 11);
  test::Mlp<float> nf(2, 8, 3, 11);
  for (int k = 0; k < 4; ++k) nf.params()[size_t(k)].value() = nd.params()[size_t(k)].value().cast<float>();
  Rng r(12);
  Tensor<double> xd = randn<double>({5, 2}, r), yd = randn<double>({5, 3}, r);
  Tensor<float> xf = xd.cast<float>(), yf = yd.cast<float>();
  for (int s = 0; s < 20; ++s) {
    double ld = nd.step(xd, yd, 0.1);
    float lf = nf.step(xf, yf, 0.1f);
    CHECK(double(lf) == doctest::Approx(ld).epsilon(2e-5));
  }
  for (int k = 0; k < 4; ++k) {
    const auto &a = nd.params()[size_t(k)].value(), b = nf.params()[size_t(k)].value().cast<double>();
    for (int64_t i = 0; i < a.numel(); ++i) CHECK(b[i] == doctest::Approx(a[i]).epsilon(1e-4).scale(1.0));
  }
}

TEST_CASE("engine: same seed gives bit-identical training, and reductions ignore the thread count") {
  auto train = [](uint64_t seed) {
    test::Mlp<float> net(1, 32, 1, seed);
    Tensor<float> x, y;
    test::toy_batch<float>(64, seed + 1, x, y);
    for (int s = 0; s < 50; ++s) net.step(x, y, 0.05f);
    return net.params()[0].value().clone();
  };
  Tensor<float> a = train(5), b = train(5), c = train(6);
  REQUIRE(a.numel() == b.numel());
  CHECK(std::memcmp(a.data(), b.data(), sizeof(float) * size_t(a.numel())) == 0);
  CHECK(std::memcmp(a.data(), c.data(), sizeof(float) * size_t(a.numel())) != 0);

  // above the parallel threshold: 1 thread and 2 threads give the same bits
  Rng r(8);
  auto big = constant(randn<float>({300, 400}, r));
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  float s1 = sum(big).value()[0], m1 = mean(square(big)).value()[0];
  omp_set_num_threads(2);
  float s2 = sum(big).value()[0], m2 = mean(square(big)).value()[0];
  omp_set_num_threads(saved);
  CHECK(std::memcmp(&s1, &s2, sizeof s1) == 0);
  CHECK(std::memcmp(&m1, &m2, sizeof m1) == 0);
}

TEST_CASE("engine: float tanh is within a few ulp of the double one, passes NaN, ignores threads") {
  // float tanh is vectorised (Eigen's rational approximation), double stays std::tanh
  const int64_t n = 100000;  // above the parallel threshold, not a multiple of a block
  auto xs = Tensor<float>::uninit({n});
  for (int64_t i = 0; i < n; ++i) xs[i] = -20.0f + 40.0f * float(i) / float(n);
  const float special[] = {0.0f, -0.0f, 1e-30f, -1e-30f, 1e-6f, 3e-4f, 0.5f, -9.0f, 1e30f, INFINITY, -INFINITY, NAN};
  for (int64_t i = 0; i < 12; ++i) xs[i * 997] = special[i];
  auto x = parameter(xs);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  Tensor<float> y1 = tanh(x).value().clone();
  omp_set_num_threads(2);
  auto y = tanh(x);
  omp_set_num_threads(saved);
  CHECK(std::memcmp(y1.data(), y.value().data(), sizeof(float) * size_t(n)) == 0);
  double worst = 0;
  int64_t above_one = 0;
  for (int64_t i = 0; i < n; ++i) {
    const double ref = std::tanh(double(xs[i]));
    const float v = y.value()[i];
    if (std::isnan(xs[i])) {
      CHECK(std::isnan(v));
      continue;
    }
    worst = std::max(worst, std::abs(double(v) - ref) / std::max(std::abs(ref), 1e-30));
    above_one += std::abs(v) > 1.0f;
  }
  CHECK(above_one == 0);
  CHECK(worst < 6e-7);  // 5 ulp near 1; std::tanh in float is about 1.6e-7
  CHECK(y.value()[9 * 997] == 1.0f);
  CHECK(y.value()[10 * 997] == -1.0f);
  CHECK(y.value()[2 * 997] == 1e-30f);  // tanh(x) = x below the approximation's cut-off
  // the backward is 1 - y^2 from the stored float values
  backward(sum(y));
  for (int64_t i = 1; i < n; i += 4999) CHECK(x.grad()[i] == 1.0f - y.value()[i] * y.value()[i]);
}
