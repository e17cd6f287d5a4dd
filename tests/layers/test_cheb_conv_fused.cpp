// ChebConv with its LeakyReLU fused into the layer's output pass (cheb_conv's `leaky`, the
// networks' ChebConv(x, Activation::LeakyRelu)): the same bits as leaky_relu(cheb_conv(..)) forward
// and backward, in both evaluation orders and every bias form, and a gradient check in double. And
// the theta-first layer taken a group of meshes at a time against the whole batch at once.
#include <doctest/doctest.h>

#include <cmath>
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

struct Sizes {
  int64_t Fin, Fout;
};

// Random x [B, V, Fin], theta [K*Fin, Fout] and a bias of `kind`'s shape (drawn for None too).
template <typename T>
struct Inputs {
  Tensor<T> x, th, b;
};
template <typename T>
Inputs<T> random_inputs(int64_t B, int64_t V, int64_t K, Sizes sz, nn::BiasKind kind, uint64_t seed) {
  ag::Rng rng(seed);
  Inputs<T> in{ag::randn<T>({B, V, sz.Fin}, rng), ag::randn<T>({K * sz.Fin, sz.Fout}, rng), Tensor<T>()};
  in.b = ag::randn<T>(kind == nn::BiasKind::PerVertex ? ag::Shape{V, 1} : ag::Shape{sz.Fout}, rng);
  return in;
}

// The gradient check of a fused-LeakyReLU cheb_conv (double, K = 3) on random inputs, the bias an
// input when `kind` has one.
auto fused_gradcheck(const std::shared_ptr<const nn::ChebGraph<double>>& g, int64_t B, Sizes sz, nn::BiasKind kind,
                     nn::ChebOrder order, double slope, uint64_t seed) {
  const Inputs<double> draw = random_inputs<double>(B, g->vertices(), 3, sz, kind, seed);
  std::vector<Tensor<double>> inputs{draw.x, draw.th};
  if (kind != nn::BiasKind::None) inputs.push_back(draw.b);
  return ag::gradcheck(
      [&](const std::vector<Var<double>>& in) {
        return test::weighted_sum(
            nn::cheb_conv(g, in[0], in[1], in.size() > 2 ? in[2] : Var<double>(), kind, order, &slope), 5);
      },
      inputs);
}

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
  for (Sizes sz : {Sizes{8, 64}, Sizes{64, 64}, Sizes{64, 9}})
    for (nn::ChebOrder order : {nn::ChebOrder::ExpandFirst, nn::ChebOrder::ThetaFirst})
      for (nn::BiasKind kind : {nn::BiasKind::PerChannel, nn::BiasKind::PerVertex, nn::BiasKind::None}) {
        CAPTURE(sz.Fin);
        CAPTURE(sz.Fout);
        CAPTURE(int(order));
        CAPTURE(int(kind));
        const Inputs<float> in =
            random_inputs<float>(B, V, K, sz, kind, uint64_t(100 * sz.Fin + 10 * sz.Fout + int(kind)));
        const Run plain = run(g, in.x, in.th, in.b, kind, order, false);
        const Run fused = run(g, in.x, in.th, in.b, kind, order, true);
        CHECK(same_bits(plain.y, fused.y));
        CHECK(same_bits(plain.gx, fused.gx));
        CHECK(same_bits(plain.gtheta, fused.gtheta));
        if (kind != nn::BiasKind::None) CHECK(same_bits(plain.gbias, fused.gbias));
      }
}

TEST_CASE("cheb_conv: a fused LeakyReLU passes the gradient check in double, and a negative slope is refused") {
  auto g = std::make_shared<const nn::ChebGraph<double>>(test::small_mesh_graph(11, 6, 17));
  const int64_t V = g->vertices(), K = 3, Fin = 3, Fout = 4;
  for (nn::ChebOrder order : {nn::ChebOrder::ExpandFirst, nn::ChebOrder::ThetaFirst})
    for (nn::BiasKind kind : {nn::BiasKind::PerChannel, nn::BiasKind::PerVertex, nn::BiasKind::None}) {
      CAPTURE(int(order));
      CAPTURE(int(kind));
      const auto r = fused_gradcheck(g, 2, Sizes{Fin, Fout}, kind, order, 0.1, uint64_t(7 + int(kind)));
      INFO(r.str());
      CHECK(r.max_rel_error <= 1e-6);
    }
  ag::Rng rng(3);
  Var<double> x = ag::constant(ag::randn<double>({1, V, Fin}, rng)),
              th = ag::constant(ag::randn<double>({K * Fin, Fout}, rng));
  const double negative = -0.5;
  CHECK_THROWS_WITH_AS(nn::cheb_conv(g, x, th, Var<double>(), nn::BiasKind::None, nn::ChebOrder::Auto, &negative),
                       doctest::Contains("slope >= 0"), Error);
}

// The theta-first layer runs a group of meshes at a time (cheb_group; one mesh at a time for the
// network's wide layers). Any grouping agrees with the whole batch at once to float rounding,
// forward and for every gradient (not to the bit: BLAS rounds a row by where it falls in its
// register tiles, and a group's GEMM starts at the group's first row); a grouping repeated gives the
// same bits; a one-mesh grouping passes the gradient check.
namespace {
// dTheta is summed over every row of the batch (1505 here), group by group or at once: float
// rounding of such a sum reaches 1e-5 of it, so it is compared at 1e-4, which still catches a
// group missing or counted twice (a fifth of the sum).
bool agrees(const Tensor<float>& a, const Tensor<float>& b, float tol = 1e-5f) {
  if (a.shape() != b.shape()) return false;
  for (int64_t i = 0; i < a.numel(); ++i)
    if (std::abs(a.data()[i] - b.data()[i]) > tol * (1.0f + std::abs(b.data()[i]))) return false;
  return true;
}
}  // namespace

TEST_CASE("cheb_conv: theta first, a group of meshes at a time, agrees with the whole batch at once") {
  auto g = std::make_shared<const nn::ChebGraph<float>>(test::small_mesh_graph(301, 200, 13).cast<float>());
  const int64_t V = g->vertices(), B = 5, K = 3;
  for (int64_t whole_du : {int64_t(-1), int64_t(0)})  // dTheta over the batch here; a group at a time
  for (Sizes sz : {Sizes{64, 64}, Sizes{64, 9}, Sizes{16, 3}})
    for (nn::BiasKind kind : {nn::BiasKind::PerChannel, nn::BiasKind::PerVertex, nn::BiasKind::None})
      for (bool fused : {false, true}) {
        nn::detail::set_cheb_whole_du_bytes(whole_du);
        CAPTURE(whole_du);
        CAPTURE(sz.Fin);
        CAPTURE(sz.Fout);
        CAPTURE(int(kind));
        CAPTURE(fused);
        const Inputs<float> in =
            random_inputs<float>(B, V, K, sz, kind, uint64_t(300 * sz.Fin + 10 * sz.Fout + int(kind)));
        const int64_t mesh_bytes = V * K * sz.Fout * int64_t(sizeof(float));
        nn::detail::set_cheb_group_bytes(B * mesh_bytes);
        REQUIRE(nn::cheb_group(B, V, K * sz.Fout, sizeof(float)) == B);
        const Run whole = run(g, in.x, in.th, in.b, kind, nn::ChebOrder::ThetaFirst, fused);
        for (int64_t meshes : {1, 2}) {
          CAPTURE(meshes);
          nn::detail::set_cheb_group_bytes(meshes * mesh_bytes);
          REQUIRE(nn::cheb_group(B, V, K * sz.Fout, sizeof(float)) == meshes);  // groups of 2, 2, 1 for meshes = 2
          const Run grouped = run(g, in.x, in.th, in.b, kind, nn::ChebOrder::ThetaFirst, fused);
          const Run again = run(g, in.x, in.th, in.b, kind, nn::ChebOrder::ThetaFirst, fused);
          nn::detail::set_cheb_group_bytes(0);
          CHECK(agrees(grouped.y, whole.y));
          CHECK(agrees(grouped.gx, whole.gx));
          CHECK(agrees(grouped.gtheta, whole.gtheta, 1e-4f));
          if (kind != nn::BiasKind::None) CHECK(agrees(grouped.gbias, whole.gbias));
          CHECK(same_bits(grouped.y, again.y));
          CHECK(same_bits(grouped.gx, again.gx));
          CHECK(same_bits(grouped.gtheta, again.gtheta));
        }
        nn::detail::set_cheb_whole_du_bytes(-1);
      }
}

TEST_CASE("cheb_conv: theta first a mesh at a time passes the gradient check in double") {
  auto g = std::make_shared<const nn::ChebGraph<double>>(test::small_mesh_graph(11, 6, 17));
  const int64_t V = g->vertices(), B = 3, K = 3, Fin = 4, Fout = 3;
  nn::detail::set_cheb_group_bytes(1);
  REQUIRE(nn::cheb_group(B, V, K * Fout, sizeof(double)) == 1);
  for (nn::BiasKind kind : {nn::BiasKind::PerChannel, nn::BiasKind::PerVertex, nn::BiasKind::None}) {
    CAPTURE(int(kind));
    const auto r =
        fused_gradcheck(g, B, Sizes{Fin, Fout}, kind, nn::ChebOrder::ThetaFirst, 0.1, uint64_t(17 + int(kind)));
    INFO(r.str());
    CHECK(r.max_rel_error <= 1e-6);
  }
  nn::detail::set_cheb_group_bytes(0);
}
