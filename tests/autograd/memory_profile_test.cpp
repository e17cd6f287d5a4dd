// The block cache behind large tensors, and the tape's per-op profile.
#include <doctest/doctest.h>

#include <cstdint>

#include "autograd/autograd.hpp"

using namespace mg::ag;

#ifndef MG_BLOCK_CACHE_BYPASS
TEST_CASE("memory: a large tensor freed and allocated again reuses its block without new mappings") {
  auto& cache = BlockCache::instance();
  cache.trim();                    // blocks cached by earlier tests must not take part
  const Shape big{3, 1000, 1000};  // 12 MB of float: above the cache threshold
  const void* first = nullptr;
  {
    Tensor<float> t = Tensor<float>::uninit(big);
    first = t.data();
    CHECK(reinterpret_cast<uintptr_t>(first) % BlockCache::kGranule == 0);
    t.fill(1.5f);
  }
  const auto before = cache.stats();
  for (int i = 0; i < 5; ++i) {
    Tensor<float> t(big);  // the zeroing constructor must still give zeros on a reused block
    CHECK(t.data() == first);
    CHECK(t[0] == 0.0f);
    CHECK(t[t.numel() - 1] == 0.0f);
  }
  const auto after = cache.stats();
  CHECK(after.misses == before.misses);
  CHECK(after.hits == before.hits + 5);
  CHECK(after.mapped_bytes == before.mapped_bytes);
}

TEST_CASE("memory: a request much smaller than every cached block maps a new one and trim unmaps the cache") {
  auto& cache = BlockCache::instance();
  cache.trim();
  { Tensor<float> huge = Tensor<float>::uninit({40, 1000, 1000}); }  // 160 MB, now cached
  CHECK(cache.stats().cached_bytes >= size_t(160e6));
  const auto misses = cache.stats().misses;
  { Tensor<float> small = Tensor<float>::uninit({1, 1000, 1000}); }  // 4 MB: not served from 160 MB
  CHECK(cache.stats().misses == misses + 1);
  cache.trim();
  CHECK(cache.stats().cached_bytes == 0);
}
#endif

TEST_CASE("memory: small tensors and moved-from tensors keep working next to cached ones") {
  Tensor<double> a = Tensor<double>::from({2}, {1.0, 2.0});
  Tensor<double> b = Tensor<double>::uninit({300, 1000});  // 2.4 MB
  b.fill(3.0);
  Tensor<double> c = std::move(b);
  CHECK(c[299999] == 3.0);
  Tensor<double> d = c;  // deep copy into its own block
  CHECK(d.data() != c.data());
  CHECK(d[0] == 3.0);
  c = std::move(a);
  CHECK(c.numel() == 2);
  CHECK(c[1] == 2.0);
}

TEST_CASE("profile: every op of a forward and backward is counted and timed by name") {
  auto x = parameter(Tensor<double>::from({2, 3}, {0.1, -0.2, 0.3, 0.4, -0.5, 0.6}));
  auto w = parameter(Tensor<double>::from({3, 2}, {1, 2, 3, 4, 5, 6}));
  OpProfile::start();
  for (int i = 0; i < 3; ++i) {
    auto loss = sum(tanh(matmul(x, w)));
    backward(loss);
  }
  OpProfile::stop();
  const auto& s = OpProfile::stats();
  REQUIRE(s.count("matmul") == 1);
  REQUIRE(s.count("tanh") == 1);
  CHECK(s.at("matmul").calls == 3);
  CHECK(s.at("tanh").calls == 3);
  CHECK(s.at("matmul").output_mb == doctest::Approx(3 * 4 * 8 / 1e6));
  CHECK(s.at("tanh").backward_s >= 0.0);
  // GEMM FLOPs: forward x w is 2*2*3*2 = 24 per call; backward adds dx = g w^T and dw = x^T g (24 each).
  CHECK(s.at("matmul").gflop == doctest::Approx(3 * 72 / 1e9));
  CHECK(s.at("tanh").gflop == 0.0);
  // Bytes estimated from sizes (the roofline count): tanh's forward reads 4 doubles and writes 4,
  // its backward reads the output's gradient (4) and reads and writes its input's (8): 20 a call.
  CHECK(s.at("tanh").estimated_mb == doctest::Approx(3 * 20 * 8 / 1e6));
  CHECK(s.at("tanh").moved_mb == 0.0);
  const std::string table = OpProfile::table();
  CHECK(table.find("| matmul | 3 |") != std::string::npos);
  // Stopped: nothing more is recorded.
  backward(sum(tanh(matmul(x, w))));
  CHECK(OpProfile::stats().at("matmul").calls == 3);
}

TEST_CASE("profile: bytes a kernel reports go to the next op, or to a charged row of their own") {
  auto x = parameter(Tensor<double>::from({2}, {0.1, -0.2}));
  OpProfile::start();
  OpProfile::add_bytes(1000);
  CHECK(tanh(x).value().numel() == 2);
  OpProfile::add_bytes(2e6);
  OpProfile::charge("optimizer step");
  const auto& s = OpProfile::stats();
  CHECK(s.at("tanh").moved_mb == doctest::Approx(1e-3));
  CHECK(s.at("optimizer step").moved_mb == doctest::Approx(2.0));
  CHECK(s.at("optimizer step").calls == 1);
  OpProfile::stop();
  OpProfile::add_bytes(5e6);  // not counting: dropped, not carried into the next profile
  OpProfile::start();
  OpProfile::charge("after");
  CHECK(OpProfile::stats().at("after").moved_mb == 0.0);
  OpProfile::stop();
}
