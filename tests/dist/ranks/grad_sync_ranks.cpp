// Run by tests/dist under mpirun -np N: GradSync against a plain reference on every rank. Each
// rank computes all N ranks' gradients itself (the losses depend only on the rank number), adds
// them as Σ_r w_r g_r in rank order, and checks that the distributed reduction (buckets sent
// during backward, pieces summed by their shard owners, then gathered) gives the same bits, and
// that a sharded Adam step plus allgather_values equals the whole Adam step. Exit 0 when all hold.
#include <cstdio>
#include <cstring>
#include <vector>

#include "layers/adam.hpp"
#include "layers/dist/grad_sync.hpp"

using namespace mg;

namespace {

// Five parameters, one larger than a bucket, so some buckets hold one parameter and some several.
nn::ParamStore<float> params() {
  nn::ParamStore<float> s;
  const int64_t sizes[] = {37, 1000, 5, 3000, 64};
  for (int i = 0; i < 5; ++i) {
    ag::Tensor<float> t({sizes[i]});
    for (int64_t j = 0; j < sizes[i]; ++j) t[j] = float(0.01 * double((j * 7 + i * 3) % 101) - 0.5);
    s.add("p" + std::to_string(i), t);
  }
  s.allocate();
  return s;
}

// Rank r's loss: every parameter read once, in an order that makes backward finish them at
// different nodes; its values depend on r.
ag::Var<float> loss_of(nn::ParamStore<float>& s, int r) {
  ag::Var<float> total;
  for (int i : {4, 1, 3, 0, 2}) {
    ag::Var<float> p = s.var("p" + std::to_string(i));
    ag::Var<float> term =
        ag::sum(ag::square(ag::add_scalar(ag::scale(p, 1.0f + 0.25f * float(r)), 0.1f * float(r + i))));
    total = total.defined() ? ag::add(total, term) : term;
  }
  return total;
}

}  // namespace

int main() {
  nn::dist::Comm::init();
  auto& comm = nn::dist::Comm::world();
  const int N = comm.size(), me = comm.rank();
  std::vector<float> weight(static_cast<size_t>(N));
  for (int r = 0; r < N; ++r) weight[size_t(r)] = float(double(r + 1) / double(N * (N + 1) / 2));

  // The reference: every rank's gradient, computed here, scaled and added in rank order.
  nn::ParamStore<float> ref = params();
  const int64_t n = ref.arena_size();
  std::vector<float> sum(static_cast<size_t>(n), 0.0f);
  for (int r = 0; r < N; ++r) {
    nn::ParamStore<float> s = params();
    s.zero_grad();
    ag::backward(loss_of(s, r));
    for (int64_t j = 0; j < n; ++j) {
      const float g = s.grads()[j] * weight[size_t(r)];
      sum[size_t(j)] = r == 0 ? g : sum[size_t(j)] + g;
    }
  }

  int failures = 0;
  nn::ParamStore<float> store = params();
  nn::dist::GradSync sync(store, comm, 4096);
  store.zero_grad();
  ag::Var<float> loss = loss_of(store, me);
  sync.begin(double(weight[size_t(me)]));
  ag::backward(loss, sync.hook());
  const std::string bad = sync.reduce();
  const int64_t early = sync.stats().buckets_before_end;
  sync.allgather_grads();
  if (!bad.empty() || std::memcmp(store.grads(), sum.data(), size_t(n) * sizeof(float)) != 0) {
    std::fprintf(stderr, "rank %d: the reduced gradient differs from the rank-order sum\n", me);
    ++failures;
  }
  if (sync.buckets() < 3 || early < 1) {
    std::fprintf(stderr, "rank %d: %zu buckets, %lld sent during backward\n", me, sync.buckets(), (long long)early);
    ++failures;
  }

  // A stage that freezes p1 and p3: their buckets stay local, the others reduce as before.
  {
    nn::ParamStore<float> part = params();
    nn::dist::GradSync frozen(part, comm, 4096);
    frozen.set_active({true, false, true, false, true});
    part.zero_grad();
    ag::Var<float> l = loss_of(part, me);
    frozen.begin(double(weight[size_t(me)]));
    ag::backward(l, frozen.hook());
    frozen.reduce();
    frozen.allgather_grads();
    for (int i : {0, 2, 4}) {
      const auto& e = part.entries()[size_t(i)];
      if (std::memcmp(part.grads() + e.offset, sum.data() + e.offset, size_t(e.numel) * sizeof(float)) != 0) {
        std::fprintf(stderr, "rank %d: trainable p%d's reduced gradient differs with p1, p3 frozen\n", me, i);
        ++failures;
      }
    }
    if (N > 1 && (frozen.active_elements() >= n || frozen.stats().bytes_sent >= sync.stats().bytes_sent)) {
      std::fprintf(stderr, "rank %d: frozen buckets were sent (%lld of %lld elements active, %lld vs %lld bytes)\n", me,
                   (long long)frozen.active_elements(), (long long)n, (long long)frozen.stats().bytes_sent,
                   (long long)sync.stats().bytes_sent);
      ++failures;
    }
  }

  // ZeRO stage 1: each rank steps its shard from the reduced gradient, then the shards are shared.
  nn::AdamConfig cfg;
  cfg.lr = 0.01;
  std::copy(sum.begin(), sum.end(), ref.grads());
  nn::Adam<float> whole(ref, cfg);
  whole.step();
  nn::Adam<float> shard(store, cfg, sync.shard_begin(), sync.shard_end());
  shard.step();
  sync.allgather_values();
  if (std::memcmp(store.values(), ref.values(), size_t(n) * sizeof(float)) != 0) {
    std::fprintf(stderr, "rank %d: the sharded step differs from the whole one\n", me);
    ++failures;
  }
  // And its state gathered on rank 0 is the whole optimiser's.
  nn::Adam<float> gathered(store, cfg);
  nn::dist::gather_adam(shard, me == 0 ? &gathered : nullptr, comm, sync.shard_offsets());
  if (me == 0 && (std::memcmp(gathered.m().data(), whole.m().data(), size_t(n) * sizeof(float)) != 0 ||
                  std::memcmp(gathered.v().data(), whole.v().data(), size_t(n) * sizeof(float)) != 0)) {
    std::fprintf(stderr, "rank 0: the gathered Adam state differs from the whole one\n");
    ++failures;
  }
  const std::vector<double> all = comm.allgather({double(failures)});
  double total = 0;
  for (double f : all) total += f;
  if (me == 0)
    std::printf("%d ranks, %zu buckets, %lld sent during backward: %s\n", N, sync.buckets(), (long long)early,
                total == 0 ? "identical to the reference" : "FAILED");
  nn::dist::Comm::finalize();
  return total == 0 ? 0 : 1;
}
