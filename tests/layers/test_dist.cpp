// The parts of data parallelism that one process can check against a plain reference: the shard
// split, a sharded Adam against the whole one, GradSync's buckets and its reduction on one rank,
// and the launcher checks. Two ranks: tests/dist/.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "layers/checkpoint.hpp"
#include "layers/dist/grad_sync.hpp"
#include "tests/layers/tmp_path.hpp"

using namespace mg;
using ag::Tensor;
using ag::Var;

namespace dist_test {

// Three parameters of 37, 100 and 5 elements (arena 48 + 112 + 16) with values from a fixed rule.
nn::ParamStore<float> three_params() {
  nn::ParamStore<float> s;
  const int64_t sizes[] = {37, 100, 5};
  const char* names[] = {"a.w", "b.w", "c.b"};
  for (int i = 0; i < 3; ++i) {
    Tensor<float> t({sizes[i]});
    for (int64_t j = 0; j < sizes[i]; ++j) t[j] = float(std::sin(0.7 * double(j + 13 * i)) + 0.1 * i);
    s.add(names[i], t);
  }
  s.allocate();
  return s;
}

// A loss reading c, then b, then a: backward is done with a's gradient first and c's last.
Var<float> loss_of(nn::ParamStore<float>& s) {
  Var<float> a = s.var("a.w"), b = s.var("b.w"), c = s.var("c.b");
  Var<float> lc = ag::sum(ag::square(c));
  Var<float> lb = ag::sum(ag::abs(b));
  Var<float> la = ag::sum(ag::square(ag::add_scalar(a, 0.5f)));
  return ag::add(ag::add(lc, lb), la);
}

}  // namespace dist_test

TEST_CASE("dist: shard offsets cover the arena in aligned, ordered, near-equal pieces") {
  for (int64_t size : {0, 16, 160, 1000, 4096 + 48})
    for (int ranks : {1, 2, 3, 8}) {
      CAPTURE(size);
      CAPTURE(ranks);
      const auto off = nn::dist::shard_offsets(size, ranks);
      REQUIRE(off.size() == size_t(ranks) + 1);
      CHECK(off.front() == 0);
      CHECK(off.back() == size);
      for (int r = 0; r < ranks; ++r) {
        CHECK(off[size_t(r)] <= off[size_t(r) + 1]);
        CHECK(off[size_t(r)] % 16 == 0);
        CHECK(off[size_t(r) + 1] - off[size_t(r)] <= size / ranks + 16);
      }
    }
  CHECK_THROWS_AS(nn::dist::shard_offsets(10, 0), mg::Error);
}

TEST_CASE("dist: Adam over two shards of the arena equals Adam over the whole, bit for bit") {
  nn::ParamStore<float> whole_store = dist_test::three_params(), shard_store = dist_test::three_params();
  nn::AdamConfig cfg;
  cfg.lr = 0.05;
  nn::Adam<float> whole(whole_store, cfg);
  // The cut at 64 falls inside b.w (offsets 48 .. 148): a parameter split between two ranks.
  nn::Adam<float> lo(shard_store, cfg, 0, 64), hi(shard_store, cfg, 64, shard_store.arena_size());
  CHECK(!whole.sharded());
  CHECK(lo.sharded());
  CHECK(lo.m().numel() == 64);
  CHECK(hi.m().numel() == shard_store.arena_size() - 64);
  for (auto* a : {&whole, &lo, &hi}) {
    a->set_trainable("c.", false);
    a->set_weight_decay("a.", 1e-2);
  }
  for (int step = 0; step < 4; ++step) {
    for (auto* s : {&whole_store, &shard_store}) {
      s->zero_grad();
      ag::backward(dist_test::loss_of(*s));
    }
    whole.step();
    lo.step();
    hi.step();
    CHECK(std::memcmp(whole_store.values(), shard_store.values(), size_t(whole_store.arena_size()) * sizeof(float)) ==
          0);
  }
  CHECK(std::memcmp(whole.m().data(), lo.m().data(), 64 * sizeof(float)) == 0);
  CHECK(std::memcmp(whole.v().data() + 64, hi.v().data(), size_t(hi.v().numel()) * sizeof(float)) == 0);
  CHECK(lo.steps() == whole.steps());
  CHECK(hi.steps() == whole.steps());
  CHECK(whole.steps()[2] == 0);  // frozen: not counted
  CHECK_THROWS_WITH_AS(nn::Adam<float>(shard_store, cfg, 64, 32), doctest::Contains("is not inside the arena"),
                       mg::Error);
  // A checkpoint holds the whole state: a shard is refused, not written in part.
  const std::string path = mg::test::tmp_path("dist_sharded.safetensors");
  CHECK_THROWS_WITH_AS(nn::save_checkpoint(path, shard_store, &lo, {}), doctest::Contains("sharded optimiser"),
                       mg::Error);
}

TEST_CASE("dist: GradSync on one rank sends each bucket once backward is past it and leaves the gradient exact") {
  nn::ParamStore<float> ref = dist_test::three_params(), store = dist_test::three_params();
  ref.zero_grad();
  ag::backward(dist_test::loss_of(ref));
  auto& comm = nn::dist::Comm::world();
  REQUIRE(comm.size() == 1);
  // 200-byte buckets: one per parameter.
  nn::dist::GradSync sync(store, comm, 200);
  CHECK(sync.buckets() == 3);
  CHECK(sync.shard_begin() == 0);
  CHECK(sync.shard_end() == store.arena_size());
  store.zero_grad();
  Var<float> loss = dist_test::loss_of(store);
  sync.begin(1.0);
  size_t calls = 0;
  ag::backward(loss, std::function<void(size_t)>([&](size_t k) {
                 ++calls;
                 sync.hook()(k);
               }));
  CHECK(calls > 0);
  CHECK(sync.stats().buckets_before_end == 3);  // every bucket went during the walk
  CHECK(sync.reduce().empty());
  sync.allgather_grads();
  CHECK(std::memcmp(ref.grads(), store.grads(), size_t(ref.arena_size()) * sizeof(float)) == 0);

  // A non-finite local gradient is named by its parameter (the first in arena order).
  // The name is the lowest bad parameter in the arena, whatever order the buckets were sent in.
  store.values()[160 + 1] = std::numeric_limits<float>::quiet_NaN();  // c.b[1]
  store.zero_grad();
  loss = dist_test::loss_of(store);
  sync.begin(1.0);
  ag::backward(loss, sync.hook());
  CHECK(sync.reduce() == "c.b");
  store.values()[3] = std::numeric_limits<float>::quiet_NaN();  // a.w[3] as well
  store.zero_grad();
  loss = dist_test::loss_of(store);
  sync.begin(1.0);
  ag::backward(loss, sync.hook());
  CHECK(sync.reduce() == "a.w");
}

TEST_CASE("dist: a launcher that started several ranks is refused by a build without MPI, naming what to do") {
  nn::dist::Launch l;
  CHECK(nn::dist::launch_without_mpi_error(l, false).empty());  // one process: fine either way
  l.size = 2;
  l.rank = 1;
  CHECK(nn::dist::launch_without_mpi_error(l, true).empty());
  const std::string e = nn::dist::launch_without_mpi_error(l, false);
  CHECK(e.find("built without MPI") != std::string::npos);
  CHECK(e.find("rank 1 of the 2") != std::string::npos);
  CHECK(e.find("libopenmpi-dev") != std::string::npos);
}
