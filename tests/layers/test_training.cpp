// Small end-to-end trainings in float32: an MLP on a smooth regression and a ChebConv network on a
// synthetic graph-signal task must reach a loss that no untrained model of the same shape reaches.
#include <doctest/doctest.h>

#include <cmath>

#include "graph_fixture.hpp"
#include "layers/adam.hpp"
#include "layers/cheb_conv.hpp"
#include "layers/functional.hpp"
#include "layers/linear.hpp"
#include "layers/losses.hpp"

using namespace mg;
using ag::Tensor;
using ag::Var;

namespace {

struct Mlp {
  nn::ParamStore<float> store;
  nn::Linear<float> l1, l2;
  explicit Mlp(uint64_t seed) {
    ag::Rng rng(seed);
    l1 = nn::Linear<float>(store, "mlp.l1", 3, 32, rng);
    l2 = nn::Linear<float>(store, "mlp.l2", 32, 2, rng);
  }
  Var<float> operator()(const Var<float>& x) const { return l2(nn::activate(l1(x), nn::Activation::LeakyRelu)); }
};

// y = (sin(x0 + x1), x0 * x2) on 64 points in [-1, 1]^3.
void regression_data(Tensor<float>& x, Tensor<float>& y) {
  ag::Rng rng(99);
  x = ag::rand_uniform<float>({64, 3}, -1.f, 1.f, rng);
  y = Tensor<float>({64, 2});
  for (int64_t i = 0; i < 64; ++i) {
    y[2 * i] = std::sin(x[3 * i] + x[3 * i + 1]);
    y[2 * i + 1] = x[3 * i] * x[3 * i + 2];
  }
}

template <typename Model>
float eval_loss(const Model& m, const Tensor<float>& x, const Tensor<float>& y) {
  ag::NoGrad ng;
  return nn::l1(m(ag::constant(x)), ag::constant(y)).value()[0];
}

template <typename Model>
float train(Model& m, const Tensor<float>& x, const Tensor<float>& y, int steps, double lr) {
  nn::AdamConfig cfg;
  cfg.lr = lr;
  nn::Adam<float> adam(m.store, cfg);
  for (int s = 0; s < steps; ++s) {
    m.store.zero_grad();
    ag::backward(nn::l1(m(ag::constant(x)), ag::constant(y)));
    adam.step();
  }
  return eval_loss(m, x, y);
}

}  // namespace

TEST_CASE("training: a small MLP learns a smooth regression beyond any untrained model") {
  Tensor<float> x, y;
  regression_data(x, y);
  float best_untrained = 1e30f;
  for (uint64_t seed = 1; seed <= 5; ++seed) best_untrained = std::min(best_untrained, eval_loss(Mlp(seed), x, y));
  Mlp m(1);
  float trained = train(m, x, y, 400, 1e-2);
  INFO("untrained best " << best_untrained << ", trained " << trained);
  CHECK(trained < 0.1f * best_untrained);
  CHECK(ag::tape_size<float>() == 0);
}

namespace {

struct ChebNet {
  nn::ParamStore<float> store;
  nn::ChebConv<float> c1, c2;
  ChebNet(std::shared_ptr<const nn::ChebGraph<float>> g, uint64_t seed) {
    ag::Rng rng(seed);
    c1 = nn::ChebConv<float>(store, "net.c1", g, 2, 16, 3, nn::BiasKind::PerChannel, rng);
    c2 = nn::ChebConv<float>(store, "net.c2", g, 16, 1, 3, nn::BiasKind::PerVertex, rng);
  }
  Var<float> operator()(const Var<float>& x) const { return c2(nn::activate(c1(x), nn::Activation::LeakyRelu)); }
};

}  // namespace

TEST_CASE("training: a ChebConv network learns a graph-signal task beyond any untrained model") {
  Csr<float> L = test::small_mesh_graph(40, 30, 8).cast<float>();
  auto g = std::make_shared<const nn::ChebGraph<float>>(L);
  // Target: a 2-hop filtered mix of the two input channels, y = tanh(L~ x0) + 0.5 (L~^2 x1), per mesh.
  const int64_t B = 4, V = 40;
  ag::Rng rng(5);
  Tensor<float> x = ag::randn<float>({B, V, 2}, rng), y({B, V, 1});
  for (int64_t b = 0; b < B; ++b) {
    const size_t n = static_cast<size_t>(V);
    std::vector<float> x0(n), x1(n), l0(n), l1(n), ll1(n);
    for (int64_t v = 0; v < V; ++v) {
      x0[size_t(v)] = x[(b * V + v) * 2];
      x1[size_t(v)] = x[(b * V + v) * 2 + 1];
    }
    auto apply = [&](const std::vector<float>& in, std::vector<float>& out) {
      for (int64_t r = 0; r < V; ++r) {
        float s = 0;
        for (int64_t k = L.row_ptr[size_t(r)]; k < L.row_ptr[size_t(r + 1)]; ++k)
          s += L.val[size_t(k)] * in[size_t(L.col[size_t(k)])];
        out[size_t(r)] = s;
      }
    };
    apply(x0, l0);
    apply(x1, l1);
    apply(l1, ll1);
    for (int64_t v = 0; v < V; ++v) y[b * V + v] = std::tanh(l0[size_t(v)]) + 0.5f * ll1[size_t(v)];
  }
  float best_untrained = 1e30f;
  for (uint64_t seed = 1; seed <= 5; ++seed)
    best_untrained = std::min(best_untrained, eval_loss(ChebNet(g, seed), x, y));
  ChebNet net(g, 1);
  float trained = train(net, x, y, 300, 1e-2);
  INFO("untrained best " << best_untrained << ", trained " << trained);
  CHECK(trained < 0.1f * best_untrained);
}
