// SGD with momentum (layers/optimizer.hpp) against hand-computed steps with frozen groups,
// per-group weight decay and the step-decay schedule; momentum 0 as plain gradient descent; a
// quadratic minimised; shards equal to the whole; the checkpoint round trip and a rule mismatch.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "layers/checkpoint.hpp"
#include "layers/linear.hpp"
#include "layers/optimizer.hpp"
#include "tmp_path.hpp"

using namespace mg;

namespace {

nn::OptimizerConfig sgd_config(double lr, double momentum, double wd) {
  nn::OptimizerConfig cfg;
  cfg.rule = nn::OptimizerRule::Sgd;
  cfg.lr = lr;
  cfg.momentum = momentum;
  cfg.weight_decay = wd;
  return cfg;
}

// Gradients of f = 1/2 sum c_i |p_i|^2 written straight into the grad arena: g = c_i p.
template <typename T>
void sgd_quadratic_grads(nn::ParamStore<T>& s, const std::vector<double>& c) {
  const auto& es = s.entries();
  for (size_t i = 0; i < es.size(); ++i)
    for (int64_t j = 0; j < es[i].numel; ++j) s.grads()[es[i].offset + j] = T(c[i]) * s.values()[es[i].offset + j];
}

// A small two-layer net, the same from the same seed.
struct SgdNet {
  nn::ParamStore<float> store;
  nn::Linear<float> a, b;
  explicit SgdNet(uint64_t seed) {
    ag::Rng rng(seed);
    a = nn::Linear<float>(store, "sgdnet.a", 4, 6, rng);
    b = nn::Linear<float>(store, "sgdnet.b", 6, 2, rng);
    store.allocate();
  }
  ag::Var<float> loss(uint64_t step) {
    ag::Rng rng(100 + step);
    ag::Var<float> x = ag::constant(ag::randn<float>({5, 4}, rng));
    return ag::mean(ag::square(b(ag::tanh(a(x)))));
  }
};

// Step `step` of a run: sgdnet.b is frozen for steps 0..4 (its first update comes after the
// checkpoint of the round-trip test), sgdnet.a's weight decay differs; lr by StepDecay per step.
void sgd_net_step(SgdNet& n, nn::Optimizer<float>& opt, int step) {
  opt.set_trainable("sgdnet.b", step >= 5);
  opt.set_lr(nn::StepDecay{0.05, 0.99, 1}.lr(step));
  n.store.zero_grad();
  ag::backward(n.loss(uint64_t(step)));
  opt.step();
}

bool sgd_same_bytes(const void* a, const void* b, size_t n) { return std::memcmp(a, b, n) == 0; }

}  // namespace

TEST_CASE("sgd: hand-computed steps with momentum 0.9, weight decay 5e-4, frozen and per-group decay, StepDecay") {
  nn::ParamStore<double> store;
  store.add("enc.a", ag::Tensor<double>::from({2}, {1.0, -2.0}));
  store.add("enc.b", ag::Tensor<double>::from({1}, {0.5}));
  store.add("dec.w", ag::Tensor<double>::from({2}, {3.0, -1.0}));
  const std::vector<double> c = {2.0, 1.0, 0.5};
  const nn::StepDecay sched{0.1, 0.99, 1};
  nn::Optimizer<double> sgd(store, sgd_config(sched.lr(0), 0.9, 5e-4));
  CHECK(sgd.rule() == nn::OptimizerRule::Sgd);
  CHECK(sgd.v().numel() == 0);  // one buffer only
  CHECK(sgd.m().numel() == store.arena_size());
  CHECK(sgd.set_weight_decay("dec.", 1e-3) == 1);
  CHECK(sgd.set_trainable("enc.b", false) == 1);

  // The rule by hand: g' = c p + wd p; buf = g' on the first step, else 0.9 buf + g'; p -= lr buf.
  std::vector<std::vector<double>> p = {{1.0, -2.0}, {0.5}, {3.0, -1.0}}, buf = {{0, 0}, {0}, {0, 0}};
  const double wd[3] = {5e-4, 5e-4, 1e-3};
  int64_t t[3] = {0, 0, 0};
  for (int64_t epoch = 0; epoch < 6; ++epoch) {
    CAPTURE(epoch);
    if (epoch == 3) CHECK(sgd.set_trainable("enc.", true) == 2);
    const double lr = sched.lr(epoch);
    sgd.set_lr(lr);
    sgd_quadratic_grads(store, c);
    sgd.step();
    for (int i = 0; i < 3; ++i) {
      if (i == 1 && epoch < 3) continue;  // frozen: neither updated nor counted
      ++t[i];
      for (size_t j = 0; j < p[size_t(i)].size(); ++j) {
        double& pj = p[size_t(i)][j];
        double& bj = buf[size_t(i)][j];
        const double g = c[size_t(i)] * pj + wd[i] * pj;
        bj = t[i] == 1 ? g : 0.9 * bj + g;
        pj -= lr * bj;
      }
    }
    const auto& es = store.entries();
    for (int i = 0; i < 3; ++i)
      for (size_t j = 0; j < p[size_t(i)].size(); ++j) {
        CAPTURE(i);
        CHECK(store.values()[es[size_t(i)].offset + int64_t(j)] == doctest::Approx(p[size_t(i)][j]).epsilon(1e-14));
        CHECK(sgd.m()[es[size_t(i)].offset + int64_t(j)] == doctest::Approx(buf[size_t(i)][j]).epsilon(1e-14));
      }
  }
  CHECK(sgd.steps() == std::vector<int64_t>{6, 3, 6});
  CHECK(sched.lr(5) == doctest::Approx(0.1 * std::pow(0.99, 5)).epsilon(1e-15));
  CHECK_THROWS_WITH_AS(nn::Optimizer<double>(store, sgd_config(0.1, -0.5, 0)),
                       doctest::Contains("momentum -0.5 must be finite and >= 0"), Error);
  CHECK_THROWS_WITH_AS(sgd.set_trainable("zz.", false), doctest::Contains("SGD: no parameter name starts with 'zz.'"),
                       Error);
}

TEST_CASE("sgd: momentum 0 is plain gradient descent, p -= lr (g + wd p)") {
  nn::ParamStore<float> store;
  store.add("w", ag::Tensor<float>::from({3}, {1.f, -0.25f, 2.f}));
  store.add("v", ag::Tensor<float>::from({2}, {-3.f, 0.5f}));
  store.allocate();
  nn::Optimizer<float> sgd(store, sgd_config(0.05, 0.0, 5e-4));
  const std::vector<double> c = {1.5, 0.7};
  std::vector<float> ref(store.values(), store.values() + store.arena_size());
  for (int step = 0; step < 8; ++step) {
    CAPTURE(step);
    sgd_quadratic_grads(store, c);
    std::vector<float> g(store.grads(), store.grads() + store.arena_size());
    // The same update by a fresh optimiser, for which every step is a first step (buf = g'):
    // momentum 0 carries nothing from one step to the next, bit for bit.
    nn::ParamStore<float> fresh_store;
    const int64_t vo = store.entries()[1].offset;
    fresh_store.add("w", ag::Tensor<float>::from({3}, std::vector<float>(ref.begin(), ref.begin() + 3)));
    fresh_store.add("v", ag::Tensor<float>::from({2}, std::vector<float>(ref.begin() + vo, ref.begin() + vo + 2)));
    fresh_store.allocate();
    std::copy(g.begin(), g.end(), fresh_store.grads());
    nn::Optimizer<float>(fresh_store, sgd_config(0.05, 0.0, 5e-4)).step();
    sgd.step();
    for (const auto& e : store.entries())
      for (int64_t j = 0; j < e.numel; ++j) {
        const int64_t k = e.offset + j;
        ref[size_t(k)] = float(double(ref[size_t(k)]) - 0.05 * (double(g[size_t(k)]) + 5e-4 * double(ref[size_t(k)])));
        CHECK(store.values()[k] == doctest::Approx(ref[size_t(k)]).epsilon(1e-6));
        CHECK(store.values()[k] == fresh_store.values()[k]);
        ref[size_t(k)] = store.values()[k];  // follow the optimiser's own rounding
      }
  }
}

TEST_CASE("sgd: a tiny quadratic is minimised, and SGD over two shards equals SGD over the whole") {
  // f(a, b) = 1/2 (3 a^2 + 0.5 b^2) through the tape; the minimum is (0, 0).
  nn::ParamStore<double> store;
  store.add("q.a", ag::Tensor<double>::from({1}, {1.0}));
  store.add("q.b", ag::Tensor<double>::from({1}, {-2.0}));
  nn::Optimizer<double> sgd(store, sgd_config(0.1, 0.9, 0.0));
  double first = 0, last = 0;
  for (int s = 0; s < 300; ++s) {
    store.zero_grad();
    ag::Var<double> a = store.var("q.a"), b = store.var("q.b");
    auto loss = ag::scale(ag::add(ag::scale(ag::sum(ag::square(a)), 3.0), ag::scale(ag::sum(ag::square(b)), 0.5)), 0.5);
    last = loss.value()[0];
    if (s == 0) first = last;
    ag::backward(loss);
    sgd.step();
  }
  CHECK(first == doctest::Approx(0.5 * (3.0 + 0.5 * 4.0)));
  CHECK(last < 1e-12);
  CHECK(std::abs(store.values()[store.entries()[0].offset]) < 1e-6);
  CHECK(std::abs(store.values()[store.entries()[1].offset]) < 1e-6);

  // Shards: the buffer is per element, so a cut inside a parameter changes nothing.
  SgdNet whole_net(7), shard_net(7);
  nn::Optimizer<float> whole(whole_net.store, sgd_config(0.05, 0.9, 5e-4));
  const int64_t cut = 16;  // inside sgdnet.a.weight (24 values)
  nn::Optimizer<float> lo(shard_net.store, sgd_config(0.05, 0.9, 5e-4), 0, cut),
      hi(shard_net.store, sgd_config(0.05, 0.9, 5e-4), cut, shard_net.store.arena_size());
  CHECK(lo.sharded());
  CHECK(lo.m().numel() == cut);
  for (int step = 0; step < 8; ++step) {
    sgd_net_step(whole_net, whole, step);
    // both shards read the one grad arena: one backward, two half-updates
    lo.set_trainable("sgdnet.b", step >= 5);
    hi.set_trainable("sgdnet.b", step >= 5);
    lo.set_lr(nn::StepDecay{0.05, 0.99, 1}.lr(step));
    hi.set_lr(nn::StepDecay{0.05, 0.99, 1}.lr(step));
    shard_net.store.zero_grad();
    ag::backward(shard_net.loss(uint64_t(step)));
    lo.step();
    hi.step();
    CHECK(sgd_same_bytes(whole_net.store.values(), shard_net.store.values(),
                         size_t(whole_net.store.arena_size()) * sizeof(float)));
  }
  CHECK(sgd_same_bytes(whole.m().data(), lo.m().data(), size_t(cut) * sizeof(float)));
  CHECK(sgd_same_bytes(whole.m().data() + cut, hi.m().data(), size_t(hi.m().numel()) * sizeof(float)));
  CHECK(lo.steps() == whole.steps());
}

TEST_CASE("sgd: N steps straight equal k steps, save_checkpoint, load into a fresh optimiser, N - k steps") {
  const std::string path = test::tmp_path("sgd_resume.safetensors");
  const int N = 9, k = 4;
  SgdNet straight(3), first(3), resumed(11);  // resumed starts elsewhere: the load must overwrite it
  const auto cfg = sgd_config(0.05, 0.9, 5e-4);
  nn::Optimizer<float> opt_straight(straight.store, cfg), opt_first(first.store, cfg);
  for (auto* o : {&opt_straight, &opt_first}) o->set_weight_decay("sgdnet.a.", 1e-3);
  for (int s = 0; s < N; ++s) sgd_net_step(straight, opt_straight, s);
  for (int s = 0; s < k; ++s) sgd_net_step(first, opt_first, s);
  nn::CheckpointMeta meta;
  meta.step = k;
  nn::save_checkpoint(path, first.store, &opt_first, meta);

  // The file holds sgd.buf/ and sgd.t/ beside the parameters, the rule in its metadata, no adam.*.
  {
    nn::SafetensorsReader r(path);
    CHECK(r.metadata("optimizer") == "sgd");
    CHECK(r.metadata("has_optimizer") == "1");
    for (const auto& e : first.store.entries()) {
      CHECK(r.has("sgd.buf/" + e.name));
      CHECK(r.has("sgd.t/" + e.name));
      CHECK(!r.has("adam.m/" + e.name));
      CHECK(!r.has("adam.v/" + e.name));
    }
    CHECK(r.entries().size() == 3 * first.store.entries().size());
  }

  nn::Optimizer<float> opt_resumed(resumed.store, cfg);
  opt_resumed.set_weight_decay("sgdnet.a.", 1e-3);
  CHECK(nn::load_checkpoint(path, resumed.store, &opt_resumed).step == k);
  CHECK(opt_resumed.steps() == opt_first.steps());
  CHECK(opt_resumed.steps().back() == 0);  // sgdnet.b has not been updated yet
  for (int s = k; s < N; ++s) sgd_net_step(resumed, opt_resumed, s);
  const size_t bytes = size_t(straight.store.arena_size()) * sizeof(float);
  CHECK(sgd_same_bytes(straight.store.values(), resumed.store.values(), bytes));
  CHECK(sgd_same_bytes(opt_straight.m().data(), opt_resumed.m().data(), bytes));
  CHECK(opt_straight.steps() == opt_resumed.steps());

  // Parameters alone load from an SGD file too.
  SgdNet params_only(12);
  nn::load_checkpoint<float>(path, params_only.store, nullptr);
  CHECK(sgd_same_bytes(params_only.store.values(), first.store.values(), bytes));
  std::remove(path.c_str());
}

TEST_CASE("sgd: loading a checkpoint of the other optimiser rule is an error naming the file and both rules") {
  const std::string sgd_path = test::tmp_path("sgd_rule.safetensors"),
                    adam_path = test::tmp_path("adam_rule.safetensors");
  SgdNet n(5);
  nn::Optimizer<float> sgd(n.store, sgd_config(0.05, 0.9, 0.0));
  nn::Adam<float> adam(n.store, nn::AdamConfig{});
  sgd_net_step(n, sgd, 5);
  adam.step();
  nn::save_checkpoint(sgd_path, n.store, &sgd, {});
  nn::save_checkpoint(adam_path, n.store, &adam, {});
  {
    nn::SafetensorsReader r(adam_path);  // Adam files keep their old form: no 'optimizer' key
    CHECK(r.metadata().count("optimizer") == 0);
    CHECK(r.has("adam.v/sgdnet.a.weight"));
  }
  SgdNet other(6);
  std::vector<float> before(other.store.values(), other.store.values() + other.store.arena_size());
  nn::Adam<float> want_adam(other.store, nn::AdamConfig{});
  CHECK_THROWS_WITH_AS(nn::load_checkpoint(sgd_path, other.store, &want_adam),
                       (sgd_path + ": holds the state of optimiser rule 'sgd', but rule 'adam' was asked for").c_str(),
                       Error);
  nn::Optimizer<float> want_sgd(other.store, sgd_config(0.05, 0.9, 0.0));
  CHECK_THROWS_WITH_AS(nn::load_checkpoint(adam_path, other.store, &want_sgd),
                       (adam_path + ": holds the state of optimiser rule 'adam', but rule 'sgd' was asked for").c_str(),
                       Error);
  // Nothing was modified by the refused loads.
  CHECK(sgd_same_bytes(before.data(), other.store.values(), before.size() * sizeof(float)));
  std::remove(sgd_path.c_str());
  std::remove(adam_path.c_str());
}
