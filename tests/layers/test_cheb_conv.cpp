// ChebConv: gradient checks (double) for K = 1, 2, 3, batch 1 and 3, both bias forms; the float
// layer against the dense reference; the module's parameters and shape errors.
#include <doctest/doctest.h>

#include "graph_fixture.hpp"
#include "layers/cheb_conv.hpp"
#include "tests/layers/cheb_reference.hpp"
#include "param_check.hpp"

using namespace mg;
using ag::Tensor;
using ag::Var;

namespace {

std::shared_ptr<const nn::ChebGraph<double>> small_graph() {
  return std::make_shared<const nn::ChebGraph<double>>(test::small_mesh_graph(11, 6, 17));
}

}  // namespace

TEST_CASE("cheb_conv: gradcheck in double, both evaluation orders, K = 1..4, batch 1 and 3, every bias form") {
  auto g = small_graph();
  const int64_t V = g->vertices();
  struct Sizes {
    int64_t Fin, Fout;
  };
  for (Sizes sz : {Sizes{2, 3}, Sizes{3, 3}, Sizes{4, 2}})
    for (nn::ChebOrder order : {nn::ChebOrder::ExpandFirst, nn::ChebOrder::ThetaFirst})
      for (int64_t K : {1, 2, 3, 4})
        for (int64_t B : {1, 3})
          for (nn::BiasKind kind : {nn::BiasKind::PerChannel, nn::BiasKind::PerVertex, nn::BiasKind::None}) {
            const int64_t Fin = sz.Fin, Fout = sz.Fout;
            CAPTURE(Fin);
            CAPTURE(Fout);
            CAPTURE(int(order));
            CAPTURE(K);
            CAPTURE(B);
            CAPTURE(int(kind));
            ag::Rng rng(uint64_t(1000 * Fin + 100 * K + 10 * B + int(kind)));
            std::vector<Tensor<double>> inputs{ag::randn<double>({B, V, Fin}, rng),
                                               ag::randn<double>({K * Fin, Fout}, rng)};
            if (kind == nn::BiasKind::PerChannel) inputs.push_back(ag::randn<double>({Fout}, rng));
            if (kind == nn::BiasKind::PerVertex) inputs.push_back(ag::randn<double>({V, 1}, rng));
            auto r = ag::gradcheck(
                [&](const std::vector<Var<double>>& in) {
                  Var<double> y = nn::cheb_conv(g, in[0], in[1], in.size() > 2 ? in[2] : Var<double>(), kind, order);
                  return test::weighted_sum(y, 5);
                },
                inputs);
            INFO(r.str());
            CHECK(r.max_rel_error <= 1e-6);
          }
}

TEST_CASE("cheb_conv: an input with several consumers gets the sum of their gradients, whichever runs first") {
  // The first consumer's backward stores into x's fresh grad, the later ones add (record_writing):
  // x feeds two layers of each evaluation order and a square, and theta is shared by two layers.
  auto g = small_graph();
  const int64_t V = g->vertices(), B = 2, Fin = 3, Fout = 2, K = 3;
  ag::Rng rng(77);
  std::vector<Tensor<double>> inputs{ag::randn<double>({B, V, Fin}, rng), ag::randn<double>({K * Fin, Fout}, rng),
                                     ag::randn<double>({K * Fin, Fout}, rng)};
  for (int first = 0; first < 2; ++first) {
    CAPTURE(first);
    auto r = ag::gradcheck(
        [&](const std::vector<Var<double>>& in) {
          auto a = nn::cheb_conv(g, in[0], in[1], Var<double>(), nn::BiasKind::None, nn::ChebOrder::ThetaFirst);
          auto b = nn::cheb_conv(g, in[0], in[2], Var<double>(), nn::BiasKind::None, nn::ChebOrder::ExpandFirst);
          auto c = nn::cheb_conv(g, in[0], in[1], Var<double>(), nn::BiasKind::None, nn::ChebOrder::ExpandFirst);
          auto y = first ? ag::add(ag::add(a, b), c) : ag::add(c, ag::add(b, a));
          return ag::add(test::weighted_sum(y, 5), ag::sum(ag::square(in[0])));
        },
        inputs);
    INFO(r.str());
    CHECK(r.max_rel_error <= 1e-6);
  }
}

TEST_CASE("cheb_conv: float layer in either order matches the dense reference (both bias forms, batch 1 and 4)") {
  Csr<double> Ld = test::small_mesh_graph(40, 30, 2);
  Csr<float> L = Ld.cast<float>();
  auto g = std::make_shared<const nn::ChebGraph<float>>(L);
  const int64_t V = 40;
  struct Sizes {
    int64_t Fin, Fout, K;
  };
  for (Sizes sz : {Sizes{5, 7, 3}, Sizes{7, 7, 3}, Sizes{9, 4, 3}, Sizes{9, 4, 5}})
    for (nn::ChebOrder order : {nn::ChebOrder::Auto, nn::ChebOrder::ExpandFirst, nn::ChebOrder::ThetaFirst})
      for (int64_t B : {1, 4})
        for (bool per_vertex : {false, true}) {
          const int64_t Fin = sz.Fin, Fout = sz.Fout, K = sz.K;
          CAPTURE(Fin);
          CAPTURE(Fout);
          CAPTURE(K);
          CAPTURE(int(order));
          CAPTURE(B);
          auto x = test::random_values<float>(size_t(B * V * Fin), 31);
          auto th = test::random_values<float>(size_t(K * Fin * Fout), 32);
          auto bias = test::random_values<float>(size_t(per_vertex ? V : Fout), 33);
          Var<float> y = nn::cheb_conv(
              g, ag::constant(Tensor<float>::from({B, V, Fin}, x)),
              ag::constant(Tensor<float>::from({K * Fin, Fout}, th)),
              ag::constant(per_vertex ? Tensor<float>::from({V, 1}, bias) : Tensor<float>::from({Fout}, bias)),
              per_vertex ? nn::BiasKind::PerVertex : nn::BiasKind::PerChannel, order);
          auto ref = nn::reference::cheb_conv(L, x, B, K, Fin, th, Fout, bias, per_vertex);
          REQUIRE(y.shape() == ag::Shape{B, V, Fout});
          double worst = 0;
          for (size_t i = 0; i < ref.size(); ++i)
            worst = std::max(worst, std::abs(double(y.value()[int64_t(i)]) - ref[i]) / (1.0 + std::abs(ref[i])));
          CHECK(worst < 1e-5);
        }
}

TEST_CASE("cheb_conv: the module registers theta [K*in, out] and its bias, and its gradients are right") {
  auto g = small_graph();
  nn::ParamStore<double> store;
  ag::Rng rng(9);
  nn::ChebConv<double> conv(store, "enc.cheb0", g, 2, 4, 3, nn::BiasKind::PerVertex, rng);
  CHECK(store.var("enc.cheb0.theta").shape() == ag::Shape{6, 4});
  CHECK(store.var("enc.cheb0.bias").shape() == ag::Shape{11, 1});
  // Glorot-uniform: |theta| <= sqrt(6 / (in + out)), and not all zero; bias zero.
  const Tensor<double>& th = store.var("enc.cheb0.theta").value();
  double mx = 0;
  for (int64_t i = 0; i < th.numel(); ++i) mx = std::max(mx, std::abs(th[i]));
  CHECK(mx <= std::sqrt(6.0 / 6.0));
  CHECK(mx > 0.1);
  CHECK(store.var("enc.cheb0.bias").value().vec().cwiseAbs().maxCoeff() == 0.0);
  store.values()[store.entries()[1].offset + 3] = 0.5;  // a non-zero bias so its gradient path matters
  Var<double> x = ag::constant(ag::randn<double>({2, 11, 2}, rng));
  double err = test::param_gradcheck(store, [&] { return test::weighted_sum(conv(x), 3); });
  CHECK(err <= 1e-6);
}

TEST_CASE("cheb_conv: shape errors name what was expected") {
  auto g = small_graph();
  Var<double> x = ag::parameter(Tensor<double>({1, 10, 2}));
  Var<double> th = ag::parameter(Tensor<double>({6, 3}));
  Var<double> b = ag::parameter(Tensor<double>({3}));
  CHECK_THROWS_WITH_AS(nn::cheb_conv(g, x, th, b, nn::BiasKind::PerChannel), doctest::Contains("is not [B, 11, Fin]"),
                       mg::Error);
  Var<double> x11 = ag::parameter(Tensor<double>({1, 11, 4}));
  CHECK_THROWS_WITH_AS(nn::cheb_conv(g, x11, th, b, nn::BiasKind::PerChannel), doctest::Contains("theta shape [6, 3]"),
                       mg::Error);
  Var<double> x2 = ag::parameter(Tensor<double>({1, 11, 2}));
  CHECK_THROWS_WITH_AS(nn::cheb_conv(g, x2, th, b, nn::BiasKind::PerVertex), doctest::Contains("expected [11, 1]"),
                       mg::Error);
}
