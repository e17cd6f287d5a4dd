// ChebConv with its LeakyReLU fused into the layer's output pass (cheb_conv's `leaky`, the
// networks' ChebConv(x, Activation::LeakyRelu)): the same bits as leaky_relu(cheb_conv(..)) forward
// and backward, in both evaluation orders and every bias form, and a gradient check in double.
#include <doctest/doctest.h>

#include <cstring>

#include "graph_fixture.hpp"
#include "layers/cheb_conv.hpp"
#include "param_check.hpp"

using namespace mg;
using ag::Tensor;
using ag::Var;

namespace {

template <typename T>
bool same_bits(const Tensor<T>& a, const Tensor<T>& b) {
  return a.shape() == b.shape() && std::memcmp(a.data(), b.data(), size_t(a.numel()) * sizeof(T)) == 0;
}

struct Run {
  Tensor<float> y, gx, gtheta, gbias;
};

// y = act(cheb_conv(x)), loss = weighted sum of y; the values and every input's gradient.
Run run(const std::shared_ptr<const nn::ChebGraph<float>>& g, const Tensor<float>& x0, const Tensor<float>& th0,
        const Tensor<float>& b0, nn::BiasKind kind, nn::ChebOrder order, bool fused) {
  Var<float> x = ag::parameter(x0.clone()), th = ag::parameter(th0.clone());
  Var<float> b = kind == nn::BiasKind::None ? Var<float>() : ag::parameter(b0.clone());
  const float slope = float(nn::kLeakySlope);
  Var<float> y = fused ? nn::cheb_conv(g, x, th, b, kind, order, &slope)
                       : ag::leaky_relu(nn::cheb_conv(g, x, th, b, kind, order), slope);
  ag::backward(test::weighted_sum(y, 7));
  Run r{y.value().clone(), x.grad().clone(), th.grad().clone(), Tensor<float>()};
  if (b.defined()) r.gbias = b.grad().clone();
  return r;
}

}  // namespace

TEST_CASE("cheb_conv: a fused LeakyReLU gives the bits of leaky_relu(cheb_conv) in both orders and every bias form") {
  // 301 vertices and 64 channels at batch 3: the threaded output pass and several bias blocks run.
  auto g = std::make_shared<const nn::ChebGraph<float>>(test::small_mesh_graph(301, 200, 13).cast<float>());
  const int64_t V = g->vertices(), B = 3, K = 3;
  struct Sizes { int64_t Fin, Fout; };
  for (Sizes sz : {Sizes{8, 64}, Sizes{64, 64}, Sizes{64, 9}})
    for (nn::ChebOrder order : {nn::ChebOrder::ExpandFirst, nn::ChebOrder::ThetaFirst})
      for (nn::BiasKind kind : {nn::BiasKind::PerChannel, nn::BiasKind::PerVertex, nn::BiasKind::None}) {
        CAPTURE(sz.Fin);
        CAPTURE(sz.Fout);
        CAPTURE(int(order));
        CAPTURE(int(kind));
        ag::Rng rng(uint64_t(100 * sz.Fin + 10 * sz.Fout + int(kind)));
        const Tensor<float> x = ag::randn<float>({B, V, sz.Fin}, rng), th = ag::randn<float>({K * sz.Fin, sz.Fout}, rng);
        const Tensor<float> b = ag::randn<float>(kind == nn::BiasKind::PerVertex ? ag::Shape{V, 1} : ag::Shape{sz.Fout}, rng);
        const Run plain = run(g, x, th, b, kind, order, false), fused = run(g, x, th, b, kind, order, true);
        CHECK(same_bits(plain.y, fused.y));
        CHECK(same_bits(plain.gx, fused.gx));
        CHECK(same_bits(plain.gtheta, fused.gtheta));
        if (kind != nn::BiasKind::None) CHECK(same_bits(plain.gbias, fused.gbias));
      }
}

TEST_CASE("cheb_conv: a fused LeakyReLU passes the gradient check in double, and a negative slope is refused") {
  auto g = std::make_shared<const nn::ChebGraph<double>>(test::small_mesh_graph(11, 6, 17));
  const int64_t V = g->vertices(), B = 2, K = 3, Fin = 3, Fout = 4;
  const double slope = 0.1;
  for (nn::ChebOrder order : {nn::ChebOrder::ExpandFirst, nn::ChebOrder::ThetaFirst})
    for (nn::BiasKind kind : {nn::BiasKind::PerChannel, nn::BiasKind::PerVertex, nn::BiasKind::None}) {
      CAPTURE(int(order));
      CAPTURE(int(kind));
      ag::Rng rng(uint64_t(7 + int(kind)));
      std::vector<Tensor<double>> inputs{ag::randn<double>({B, V, Fin}, rng), ag::randn<double>({K * Fin, Fout}, rng)};
      if (kind == nn::BiasKind::PerChannel) inputs.push_back(ag::randn<double>({Fout}, rng));
      if (kind == nn::BiasKind::PerVertex) inputs.push_back(ag::randn<double>({V, 1}, rng));
      auto r = ag::gradcheck(
          [&](const std::vector<Var<double>>& in) {
            return test::weighted_sum(
                nn::cheb_conv(g, in[0], in[1], in.size() > 2 ? in[2] : Var<double>(), kind, order, &slope), 5);
          },
          inputs);
      INFO(r.str());
      CHECK(r.max_rel_error <= 1e-6);
    }
  ag::Rng rng(3);
  Var<double> x = ag::constant(ag::randn<double>({1, V, Fin}, rng)), th = ag::constant(ag::randn<double>({K * Fin, Fout}, rng));
  const double negative = -0.5;
  CHECK_THROWS_WITH_AS(nn::cheb_conv(g, x, th, Var<double>(), nn::BiasKind::None, nn::ChebOrder::Auto, &negative),
                       doctest::Contains("slope >= 0"), Error);
}
