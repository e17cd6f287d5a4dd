// A gradient check for every op, ggml test-grad0 style: random small shapes (1-4 per dim),
// several seeds, inputs inside each op's safe domain. Each output is reduced to a scalar through
// fixed random weights, so every output element receives a different upstream gradient.
// Error measure (gradcheck.hpp): max_j |a_j - n_j| / max(1, |a_j|, |n_j|) <= 1e-6.
#include <doctest/doctest.h>

#include "autograd/autograd.hpp"

using namespace mg::ag;
using Vars = std::vector<Var<double>>;
using Fn = std::function<Var<double>(const Vars&)>;

namespace {

constexpr double kTol = 1e-6;
constexpr uint64_t kSeeds = 6;

int64_t dim_1to4(Rng& r) { return 1 + int64_t(r.next_u64() % 4); }
Shape random_shape(Rng& r, int rank) {
  Shape s;
  for (int i = 0; i < rank; ++i) s.push_back(dim_1to4(r));
  return s;
}
int random_rank(Rng& r, int lo, int hi) { return lo + int(r.next_u64() % uint64_t(hi - lo + 1)); }

// |x| in [0.1, 2] with a random sign: keeps abs, leaky_relu and l1 away from their kinks
// (the central difference step is 1e-6).
Tensor<double> away_from_zero(Shape s, Rng& r) {
  auto t = rand_uniform<double>(std::move(s), 0.1, 2.0, r);
  for (int64_t i = 0; i < t.numel(); ++i)
    if (r.uniform() < 0.5) t[i] = -t[i];
  return t;
}

// sum_i w_i y_i with w ~ N(0,1) fixed by the seed (rebuilt identically on every call of f).
Var<double> weigh(const Var<double>& y, uint64_t seed) {
  Rng r(seed * 7919 + 17);
  return sum(mul(y, constant(randn<double>(y.shape(), r))));
}

void expect_ok(const char* op, uint64_t seed, const Fn& f, const std::vector<Tensor<double>>& inputs) {
  GradCheckResult r = gradcheck(f, inputs);
  std::string shapes;
  for (auto& x : inputs) shapes += shape_str(x.shape()) + " ";
  INFO(op, " seed ", seed, " inputs ", shapes, ": ", r.str());
  CHECK(r.input >= 0);
  CHECK(r.max_rel_error <= kTol);
}

template <typename Op>
void check_unary(const char* name, Op op, bool positive, bool avoid_zero) {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed);
    Shape s = random_shape(r, random_rank(r, 0, 4));
    Tensor<double> x = positive     ? rand_uniform<double>(s, 0.1, 3.0, r)
                       : avoid_zero ? away_from_zero(s, r)
                                    : randn<double>(s, r);
    expect_ok(name, seed, [&](const Vars& v) { return weigh(op(v[0]), seed); }, {x});
  }
}

template <typename Op>
void check_binary(const char* name, Op op) {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 100);
    Shape s = random_shape(r, random_rank(r, 0, 4));
    expect_ok(name, seed, [&](const Vars& v) { return weigh(op(v[0], v[1]), seed); },
              {randn<double>(s, r), randn<double>(s, r)});
  }
}

}  // namespace

TEST_CASE("gradcheck: add, sub, mul") {
  check_binary("add", [](auto a, auto b) { return add(a, b); });
  check_binary("sub", [](auto a, auto b) { return sub(a, b); });
  check_binary("mul", [](auto a, auto b) { return mul(a, b); });
}

TEST_CASE("gradcheck: scale, add_scalar") {
  check_unary(
      "scale", [](auto x) { return scale(x, -1.7); }, false, false);
  check_unary(
      "add_scalar", [](auto x) { return add_scalar(x, 0.3); }, false, false);
}

TEST_CASE("gradcheck: abs, leaky_relu (away from the kink)") {
  check_unary(
      "abs", [](auto x) { return abs(x); }, false, true);
  check_unary(
      "leaky_relu", [](auto x) { return leaky_relu(x, 0.2); }, false, true);
  check_unary(
      "relu (leaky_relu slope 0)", [](auto x) { return leaky_relu(x, 0.0); }, false, true);
}

TEST_CASE("gradcheck: square, exp, log (positive), tanh, sigmoid") {
  check_unary(
      "square", [](auto x) { return square(x); }, false, false);
  check_unary(
      "exp", [](auto x) { return exp(x); }, false, false);
  check_unary(
      "log", [](auto x) { return log(x); }, true, false);
  check_unary(
      "tanh", [](auto x) { return tanh(x); }, false, false);
  check_unary(
      "sigmoid", [](auto x) { return sigmoid(scale(x, 3.0)); }, false, false);
}

TEST_CASE("gradcheck: sum, mean") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 200);
    Tensor<double> x = randn<double>(random_shape(r, random_rank(r, 0, 4)), r);
    // square in front, so the check sees a gradient that differs per element
    expect_ok("sum", seed, [](const Vars& v) { return sum(square(v[0])); }, {x});
    expect_ok("mean", seed, [](const Vars& v) { return mean(square(v[0])); }, {x});
    expect_ok("sum alone", seed, [](const Vars& v) { return sum(v[0]); }, {x});
  }
}

TEST_CASE("gradcheck: matmul") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 300);
    int64_t M = dim_1to4(r), K = dim_1to4(r), N = dim_1to4(r);
    expect_ok("matmul", seed, [&](const Vars& v) { return weigh(matmul(v[0], v[1]), seed); },
              {randn<double>({M, K}, r), randn<double>({K, N}, r)});
  }
}

TEST_CASE("gradcheck: bmm, batched and with a shared right operand") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 400);
    int64_t B = dim_1to4(r), M = dim_1to4(r), K = dim_1to4(r), N = dim_1to4(r);
    expect_ok("bmm", seed, [&](const Vars& v) { return weigh(bmm(v[0], v[1]), seed); },
              {randn<double>({B, M, K}, r), randn<double>({B, K, N}, r)});
    expect_ok("bmm shared", seed, [&](const Vars& v) { return weigh(bmm(v[0], v[1]), seed); },
              {randn<double>({B, M, K}, r), randn<double>({K, N}, r)});
  }
}

TEST_CASE("gradcheck: add_bias over 1..4 dims") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 500);
    Shape s = random_shape(r, random_rank(r, 1, 4));
    expect_ok("add_bias", seed, [&](const Vars& v) { return weigh(add_bias(v[0], v[1]), seed); },
              {randn<double>(s, r), randn<double>({s.back()}, r)});
  }
}

TEST_CASE("gradcheck: reshape (with -1)") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 600);
    Shape s = random_shape(r, random_rank(r, 1, 4));
    Shape target(s.rbegin(), s.rend());  // same numel, other strides
    target[0] = -1;
    expect_ok("reshape", seed, [&](const Vars& v) { return weigh(square(reshape(v[0], target)), seed); },
              {randn<double>(s, r)});
  }
}

TEST_CASE("gradcheck: concat along every axis") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 700);
    Shape s = random_shape(r, random_rank(r, 1, 4));
    int axis = int(r.next_u64() % s.size());
    std::vector<Tensor<double>> xs;
    int parts = 2 + int(r.next_u64() % 2);
    for (int k = 0; k < parts; ++k) {
      Shape sk = s;
      sk[size_t(axis)] = dim_1to4(r);
      xs.push_back(randn<double>(sk, r));
    }
    // square after concat: each piece must land in the right place to get its own gradient
    expect_ok(
        "concat", seed, [&](const Vars& v) { return weigh(square(concat(v, axis)), seed); }, xs);
    const int negative = axis - int(s.size());  // the same axis counted from the end
    expect_ok(
        "concat negative axis", seed, [&](const Vars& v) { return weigh(concat(v, negative), seed); }, xs);
  }
}

TEST_CASE("gradcheck: slice along every axis") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 800);
    Shape s = random_shape(r, random_rank(r, 1, 4));
    int axis = int(r.next_u64() % s.size());
    int64_t len = s[size_t(axis)], start = int64_t(r.next_u64() % uint64_t(len));
    int64_t length = 1 + int64_t(r.next_u64() % uint64_t(len - start));
    expect_ok("slice", seed, [&](const Vars& v) { return weigh(square(slice(v[0], axis, start, length)), seed); },
              {randn<double>(s, r)});
  }
}

TEST_CASE("gradcheck: l1_loss, plain and scaled (away from the kink)") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 900);
    Shape s = random_shape(r, random_rank(r, 1, 4));
    Tensor<double> target = randn<double>(s, r), diff = away_from_zero(s, r), pred = target.clone();
    for (int64_t i = 0; i < pred.numel(); ++i) pred[i] += diff[i];
    Tensor<double> sc = rand_uniform<double>({s.back()}, 0.5, 3.0, r);
    expect_ok("l1_loss", seed, [](const Vars& v) { return l1_loss(v[0], v[1]); }, {pred, target});
    expect_ok("l1_loss scaled", seed, [&](const Vars& v) { return l1_loss(v[0], v[1], sc); }, {pred, target});
  }
}

TEST_CASE("gradcheck: kl_normal") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 1000);
    Shape s = random_shape(r, random_rank(r, 1, 3));
    expect_ok("kl_normal", seed, [](const Vars& v) { return kl_normal(v[0], v[1]); },
              {randn<double>(s, r), rand_uniform<double>(s, -1.0, 1.0, r)});
  }
}

TEST_CASE("gradcheck: reparameterize (eps fixed by a seed built inside f)") {
  for (uint64_t seed = 0; seed < kSeeds; ++seed) {
    Rng r(seed + 1100);
    Shape s = random_shape(r, random_rank(r, 1, 3));
    expect_ok("reparameterize", seed,
              [&](const Vars& v) {
                Rng eps_rng(seed + 5);
                return weigh(reparameterize(v[0], v[1], eps_rng), seed);
              },
              {randn<double>(s, r), rand_uniform<double>(s, -1.0, 1.0, r)});
  }
}

TEST_CASE("gradcheck: a composite (MLP layer + VAE head + loss)") {
  Rng r(42);
  auto f = [](const Vars& v) {
    auto h = tanh(add_bias(matmul(v[0], v[1]), v[2]));  // [3,4]
    auto mu = slice(h, 1, 0, 2), logvar = slice(h, 1, 2, 2);
    Rng eps_rng(9);
    auto z = reparameterize(mu, logvar, eps_rng);
    return add(kl_normal(mu, logvar), l1_loss(z, v[3]));
  };
  Tensor<double> target = randn<double>({3, 2}, r);
  for (int64_t i = 0; i < target.numel(); ++i) target[i] += 10.0;  // keeps z - target away from 0
  expect_ok("composite", 0, f, {randn<double>({3, 5}, r), randn<double>({5, 4}, r), randn<double>({4}, r), target});
}

TEST_CASE("gradcheck: reports a wrong backward") {
  // A custom op y = x^2 whose backward forgets the factor 2: the check must see it.
  auto bad_square = [](const Var<double>& x) {
    Tensor<double> y = x.value().clone();
    for (int64_t i = 0; i < y.numel(); ++i) y[i] *= y[i];
    const Tensor<double>* xv = &x.value();
    return record<double>("bad_square", std::move(y), {x},
                          [xv](const Tensor<double>& g, const std::vector<Tensor<double>*>& gin) {
                            for (int64_t i = 0; i < g.numel(); ++i) (*gin[0])[i] += g[i] * (*xv)[i];
                          });
  };
  Rng r(3);
  Tensor<double> x = rand_uniform<double>({2, 3}, 1.0, 2.0, r);
  GradCheckResult res = gradcheck([&](const Vars& v) { return sum(bad_square(v[0])); }, {x});
  CHECK(res.max_rel_error > 0.3);
  CHECK(res.input == 0);
  CHECK(res.index >= 0);
  CHECK(res.str().find("input 0") != std::string::npos);
}
