// Tensor storage semantics and the deterministic generator.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>

#include "autograd/rng.hpp"
#include "autograd/tensor.hpp"

using namespace mg::ag;

TEST_CASE("tensor: shapes, zero fill, alignment, from()") {
  Tensor<float> e;
  CHECK(e.numel() == 0);
  CHECK(e.shape() == Shape{0});
  Tensor<float> s(Shape{});
  CHECK(s.numel() == 1);
  CHECK(s.dim() == 0);
  Tensor<double> t({2, 3, 4});
  CHECK(t.numel() == 24);
  CHECK(t.size(-1) == 4);
  CHECK(reinterpret_cast<uintptr_t>(t.data()) % 64 == 0);
  for (int64_t i = 0; i < t.numel(); ++i) CHECK(t[i] == 0.0);
  auto f = Tensor<int>::from({2, 2}, {1, 2, 3, 4});
  CHECK(f[3] == 4);
  CHECK(shape_str({2, 3}) == "[2, 3]");
  CHECK(shape_str({}) == "[]");
  CHECK_THROWS_WITH_AS(t.size(3), doctest::Contains("[2, 3, 4]"), mg::Error);
  CHECK_THROWS_AS(Tensor<float>({2, -1}), mg::Error);
}

TEST_CASE("tensor: copies own their elements, views alias, clone is always owning") {
  auto a = Tensor<float>::from({3}, {1, 2, 3});
  Tensor<float> b = a;
  b[0] = 9;
  CHECK(a[0] == 1);
  float buf[4] = {1, 2, 3, 4};
  auto v = Tensor<float>::view(buf, {2, 2});
  CHECK(v.is_view());
  Tensor<float> v2 = v;  // still a view of buf
  v2[3] = 40;
  CHECK(buf[3] == 40);
  Tensor<float> c = v.clone();
  CHECK_FALSE(c.is_view());
  c[0] = -1;
  CHECK(buf[0] == 1);
  Tensor<float> m = std::move(a);
  CHECK(m[2] == 3);
  CHECK(a.numel() == 0);
}

TEST_CASE("tensor: mat() maps row-major storage, cast converts") {
  auto t = Tensor<double>::from({2, 1, 3}, {1, 2, 3, 4, 5, 6});
  auto M = t.mat();
  CHECK(M.rows() == 2);
  CHECK(M.cols() == 3);
  CHECK(M(1, 0) == 4);
  M(0, 2) = 30;
  CHECK(t[2] == 30);
  CHECK(t.mat(3, 2)(2, 1) == 6);
  CHECK_THROWS_AS(t.mat(4, 2), mg::Error);
  Tensor<double> s(Shape{}, 5.0);
  CHECK(s.mat().rows() == 1);
  auto f = t.cast<float>();
  CHECK(f.shape() == t.shape());
  CHECK(f[5] == 6.f);
}

TEST_CASE("rng: same seed same stream, split streams differ, uniform range") {
  Rng a(123), b(123), c(124);
  for (int i = 0; i < 100; ++i) CHECK(a.next_u64() == b.next_u64());
  CHECK(Rng(123).next_u64() != c.next_u64());
  Rng base(7);
  Rng s0 = base.split(0), s0b = base.split(0), s1 = base.split(1);
  uint64_t x0 = s0.next_u64();
  CHECK(x0 == s0b.next_u64());
  CHECK(x0 != s1.next_u64());
  CHECK(base.next_u64() == Rng(7).next_u64());  // split does not advance the parent
  Rng u(9);
  double lo = 1, hi = 0;
  for (int i = 0; i < 10000; ++i) {
    double v = u.uniform();
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    REQUIRE(v >= 0.0);
    REQUIRE(v < 1.0);
  }
  CHECK(lo < 0.001);
  CHECK(hi > 0.999);
  double w = u.uniform(-3, -2);
  CHECK(w >= -3);
  CHECK(w < -2);
}

TEST_CASE("rng: Box-Muller normals have mean 0 and variance 1") {
  Rng r(2024);
  const int n = 200000;
  double s = 0, s2 = 0;
  for (int i = 0; i < n; ++i) {
    double v = r.normal();
    s += v;
    s2 += v * v;
  }
  double mean = s / n, var = s2 / n - mean * mean;
  CHECK(std::abs(mean) < 0.01);  // 4.5 standard errors
  CHECK(std::abs(var - 1) < 0.02);
  Rng p(1), q(1);
  auto t1 = randn<float>({3, 4}, p), t2 = randn<float>({3, 4}, q);
  for (int64_t i = 0; i < t1.numel(); ++i) CHECK(t1[i] == t2[i]);
  auto u = rand_uniform<double>({50}, 2.0, 3.0, p);
  for (int64_t i = 0; i < u.numel(); ++i) CHECK((u[i] >= 2.0 && u[i] < 3.0));
}
