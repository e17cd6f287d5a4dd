// The gradient of the plain DR decode (mesh/dr_decode_op.hpp, DrDecoder::plain_decode_vjp) and of
// the rotation exponential, against central differences in double; the op with refinement steps.
#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <random>

#include "autograd/gradcheck.hpp"
#include "autograd/ops_elementwise.hpp"
#include "autograd/ops_loss.hpp"
#include "mesh/dr_decode_op.hpp"
#include "mesh/dr_encode.hpp"

using namespace mg;
using namespace mg::mesh;

namespace {

// An n x n grid over [0, 1]^2 bent into a saddle-like bump (not flat, not symmetric), 2 triangles a cell.
Mesh bumpy_grid(int n) {
  Mesh m;
  m.V.resize(n * n, 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const double u = double(x) / (n - 1), v = double(y) / (n - 1);
      m.V.row(y * n + x) << u + 0.05 * v * v, v, 0.3 * std::sin(2.5 * u) * std::cos(1.7 * v) + 0.1 * u * v;
    }
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int y = 0; y + 1 < n; ++y)
    for (int x = 0; x + 1 < n; ++x) {
      const int a = y * n + x, b = a + 1, c = a + n, d = c + 1;
      m.F.row(f++) << a, b, d;
      m.F.row(f++) << a, d, c;
    }
  return m;
}

// DR features with S - I up to 0.15 and rotation vectors of every size the tests need: exact 0,
// inside the series range (< 0.05 rad), and up to 2.5 rad.
Features random_features(int V, uint32_t seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Features f(V, kDrDims);
  for (int i = 0; i < V; ++i) {
    for (int k = 0; k < 6; ++k) f(i, k) = 0.15 * u(g);
    const double size = i % 5 == 0 ? 0.0 : i % 5 == 1 ? 0.02 : i % 5 == 2 ? 1e-3 : 2.5;
    Eigen::Vector3d r(u(g), u(g), u(g));
    f.row(i).tail<3>() = (size * r.normalized()).transpose();
  }
  return f;
}

// Two feature sets of random_features as one batch [2, V, 9].
struct TwoMeshBatch {
  Features f0, f1;
  ag::Tensor<double> x;
};
TwoMeshBatch two_mesh_batch(int V, uint32_t seed0, uint32_t seed1) {
  TwoMeshBatch b{random_features(V, seed0), random_features(V, seed1), ag::Tensor<double>({2, V, kDrDims})};
  std::copy(b.f0.data(), b.f0.data() + b.f0.size(), b.x.data());
  std::copy(b.f1.data(), b.f1.data() + b.f1.size(), b.x.data() + b.f0.size());
  return b;
}

// Loss weights for positions [2, V, 3] that do not sum to zero per column (so the centring's
// adjoint is exercised).
ag::Tensor<double> position_weights(int V, uint32_t seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  ag::Tensor<double> w({2, V, 3});
  for (int64_t i = 0; i < w.numel(); ++i) w.data()[i] = u(g) + 0.3;
  return w;
}

}  // namespace

TEST_CASE("dr grad: rotation_exp_derivatives match central differences of rotation_exp") {
  const double eps = 1e-6;
  for (double size : {0.0, 1e-5, 1e-3, 0.03, 0.049, 0.051, 0.4, 1.5, 3.0}) {
    const Eigen::Vector3d r = size * Eigen::Vector3d(0.3, -0.8, 0.5).normalized();
    const auto dR = rotation_exp_derivatives(r);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d rp = r, rm = r;
      rp(k) += eps, rm(k) -= eps;
      const Eigen::Matrix3d num = (rotation_exp(rp) - rotation_exp(rm)) / (2 * eps);
      CAPTURE(size);
      CAPTURE(k);
      CHECK((dR[size_t(k)] - num).cwiseAbs().maxCoeff() < 1e-8);
    }
  }
}

TEST_CASE("dr grad: dr_decode_positions equals the plain decode, batched, and its gradient checks") {
  const Mesh m = bumpy_grid(6);
  const auto dec = std::make_shared<const DrDecoder>(make_dr_reference(m.V, m.F));
  const int V = int(m.V.rows());
  const auto [f0, f1, x] = two_mesh_batch(V, 7, 8);
  DecodeOptions plain;
  plain.iterations = 0;
  {
    ag::NoGrad ng;
    const ag::Tensor<double> P = dr_decode_positions<double>(dec, ag::constant(x)).value();
    const Vertices P0 = dec->decode(f0, plain), P1 = dec->decode(f1, plain);
    double worst = 0;
    for (int64_t i = 0; i < V * 3; ++i)
      worst = std::max({worst, std::abs(P.data()[i] - P0.data()[i]), std::abs(P.data()[V * 3 + i] - P1.data()[i])});
    CHECK(worst == 0.0);  // the same arithmetic, element for element
  }
  // A weighted sum of the positions as the loss.
  const ag::Tensor<double> w = position_weights(V, 3);
  auto loss = [&](const std::vector<ag::Var<double>>& in) {
    return ag::sum(ag::mul(dr_decode_positions<double>(dec, in[0]), ag::constant(w)));
  };
  const ag::GradCheckResult r = ag::gradcheck(loss, {x});
  MESSAGE("dr_decode_positions gradcheck: " << r.str());
  CHECK(r.max_rel_error < 1e-6);
}

TEST_CASE("dr grad: with refinement steps, the refined decode forward and the plain gradient backward") {
  const Mesh m = bumpy_grid(6);
  const auto dec = std::make_shared<const DrDecoder>(make_dr_reference(m.V, m.F));
  const int V = int(m.V.rows());
  const auto [f0, f1, x] = two_mesh_batch(V, 11, 12);
  const int steps = DecodeOptions().iterations;
  REQUIRE(steps > 0);
  const ag::Tensor<double> w = position_weights(V, 4);
  // Forward and gradient of sum(w · positions) through the op with `k` refinement steps.
  auto run = [&](int k) {
    auto in = ag::parameter(x);
    auto P = dr_decode_positions<double>(dec, in, k);
    ag::backward(ag::sum(ag::mul(P, ag::constant(w))));
    return std::make_pair(P.value().clone(), in.grad().clone());
  };
  const auto [P_refined, g_refined] = run(steps);
  const auto [P_plain, g_plain] = run(0);
  // The forward is the default decode, element for element.
  const Vertices D0 = dec->decode(f0), D1 = dec->decode(f1);
  double worst = 0, moved = 0;
  for (int64_t i = 0; i < V * 3; ++i) {
    worst = std::max({worst, std::abs(P_refined[i] - D0.data()[i]), std::abs(P_refined[V * 3 + i] - D1.data()[i])});
    moved = std::max(moved, std::abs(P_refined[i] - P_plain[i]));
  }
  CHECK(worst == 0.0);
  MESSAGE("refinement moves the plain decode by up to " << moved);
  CHECK(moved > 1e-6);  // the two forwards differ, so the check below is not trivially true
  // The backward is the plain decode's gradient: the refinement's correction is held constant.
  for (int64_t i = 0; i < g_plain.numel(); ++i) REQUIRE(g_refined[i] == g_plain[i]);
  CHECK_THROWS_WITH_AS(dr_decode_positions<double>(dec, ag::constant(x), -1), doctest::Contains("expected 0 or more"),
                       Error);
}

TEST_CASE("dr grad: bad shapes are refused with the expected shape in the message") {
  const Mesh m = bumpy_grid(4);
  const auto dec = std::make_shared<const DrDecoder>(make_dr_reference(m.V, m.F));
  ag::Tensor<double> x({1, 15, kDrDims});
  CHECK_THROWS_WITH_AS(dr_decode_positions<double>(dec, ag::constant(x)), doctest::Contains("expected [B, 16, 9]"),
                       Error);
  CHECK_THROWS_AS(dec->plain_decode_vjp(Features::Zero(16, 9), Vertices::Zero(15, 3)), Error);
}

TEST_CASE("dr grad: a batch element with a NaN feature decodes to NaN, the others as the plain decode") {
  const Mesh m = bumpy_grid(4);
  const auto dec = std::make_shared<const DrDecoder>(make_dr_reference(m.V, m.F));
  const Features f0 = random_features(16, 5), f1 = random_features(16, 6);
  ag::Tensor<double> x({2, 16, kDrDims});
  for (int i = 0; i < 16 * kDrDims; ++i) {
    x[i] = f0(i / kDrDims, i % kDrDims);
    x[16 * kDrDims + i] = f1(i / kDrDims, i % kDrDims);
  }
  x[16 * kDrDims + 20] = std::nan("");
  auto in = ag::parameter(x);
  ag::Var<double> P;
  REQUIRE_NOTHROW(P = dr_decode_positions<double>(dec, in));  // the decoder itself refuses NaN
  DecodeOptions plain;
  plain.iterations = 0;
  const Vertices P0 = dec->decode(f0, plain);
  for (int i = 0; i < 16 * 3; ++i) {
    CHECK(P.value()[i] == P0(i / 3, i % 3));
    CHECK(std::isnan(P.value()[16 * 3 + i]));
  }
  ag::backward(ag::sum(P));
  CHECK(std::isfinite(in.grad()[0]));
  CHECK(std::isnan(in.grad()[16 * kDrDims]));
}
