// The full model's L_total (eq. 6, every term: L_rec through the fusion net, L_dis through both
// branches twice, L_id, L_exp, both KL terms with a fixed eps) against central finite differences,
// in double on a 16-vertex grid with small channel counts, for every parameter of the store; the
// same with each stage's vertex term (L_vertices through the differentiable DR decode).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "mesh/dr_encode.hpp"
#include "models/net/cheb_graph.hpp"
#include "models/net/dr_net.hpp"
#include "models/train/run_hierarchy.hpp"
#include "tests/models/grid_fixture.hpp"

using namespace mg;
using namespace mg::model;

namespace {

ModelConfig tiny_config(bool fusion, FeatureKind kind) { return test::tiny_grid_model(fusion, kind); }

ag::Tensor<double> rand_features(ag::Shape s, ag::Rng& rng) { return ag::rand_uniform<double>(s, -0.8, 0.8, rng); }

// max over parameters of |analytic - numeric| / max(1, |a|, |n|) (the gradcheck.hpp formula).
// vertex_w > 0: the stage's "vertex_loss", decoding through the grid's DR decoder with a random
// normalisation (DR within about ±0.2 of the reference).
// The coma variant runs on an 8 x 8 grid (64 -> 16 -> 4 vertices with factor 4 and two levels).
double check_model(const ModelConfig& cfg, Stage stage, int B, bool raw_units = false, double vertex_w = 0) {
  const bool coma = cfg.variant == Variant::Coma;
  auto g = coma ? test::grid_mesh(8, 8) : test::grid_mesh(4, 4);
  auto graph = make_cheb_graph<double>(int(g.V.rows()), g.F);
  std::shared_ptr<const ComaGraphs<double>> hierarchy;
  if (coma) hierarchy = ComaGraphs<double>::from(mesh::build_hierarchy(g.V, g.F, sampling_options(cfg)));
  TrainConfig tc;
  tc.alpha_id_kld = 0.3;  // large, so that a wrong KL gradient cannot hide behind alpha = 1e-5
  tc.alpha_exp_kld = 0.2;
  if (vertex_w > 0) tc.stages[stage_name(stage)].vertex_loss = vertex_w;
  DrNet<double> net(cfg, graph, tc, hierarchy);
  const int64_t V = g.V.rows(), d = cfg.feature_dim();
  ag::Rng rng(7);
  if (raw_units) net.set_loss_scale(ag::rand_uniform<double>({V * d}, 0.05, 2.0, rng));  // "loss_units": "raw"
  if (vertex_w > 0) {
    const auto scale = ag::rand_uniform<double>({V * d}, 0.02, 0.15, rng);
    const auto centre = ag::rand_uniform<double>({V * d}, -0.05, 0.05, rng);
    auto decoder = std::make_shared<const mesh::DrDecoder>(mesh::make_dr_reference(g.V, g.F));
    net.set_positions(std::make_shared<const DecodedPositions<double>>(
        decoder, std::vector<double>(scale.data(), scale.data() + V * d),
        std::vector<double>(centre.data(), centre.data() + V * d)));
  }
  Batch<double> b;
  b.G = rand_features({B, V, d}, rng);
  b.G_id = rand_features({B, V, d}, rng);
  b.G_exp = rand_features({B, V, d}, rng);
  b.eps_id = ag::randn<double>({B, net.latent_id()}, rng);
  if (net.latent_exp()) b.eps_exp = ag::randn<double>({B, net.latent_exp()}, rng);
  auto mean_face = rand_features({B, V, d}, rng);

  auto& store = net.store();
  store.zero_grad();
  auto L = net.losses(stage, b, mean_face);
  CHECK(L.L_vertices.defined() == (vertex_w > 0));
  ag::backward(L.L_total);
  std::vector<double> analytic(store.grads(), store.grads() + store.arena_size());

  ag::NoGrad ng;
  double* p = store.values();
  double worst = 0;
  const double h = 1e-6;
  size_t checked = 0;
  for (size_t i = 0; i < store.entries().size(); ++i) {
    const auto& e = store.entries()[i];
    const bool trained =
        DrNet<double>::trainable_prefix(stage).empty() || e.name.rfind(DrNet<double>::trainable_prefix(stage), 0) == 0;
    if (!trained) continue;
    for (int64_t j = 0; j < e.numel; ++j) {
      double& x = p[e.offset + j];
      const double saved = x;
      x = saved + h;
      const double fp = net.losses(stage, b, mean_face).L_total.value()[0];
      x = saved - h;
      const double fm = net.losses(stage, b, mean_face).L_total.value()[0];
      x = saved;
      const double num = (fp - fm) / (2 * h), an = analytic[size_t(e.offset + j)];
      const double rel = std::abs(an - num) / std::max({1.0, std::abs(an), std::abs(num)});
      if (rel > worst) {
        worst = rel;
        if (rel > 1e-5) MESSAGE(e.name << "[" << j << "]: analytic " << an << " numeric " << num);
      }
      ++checked;
    }
  }
  CHECK(checked > 100);
  return worst;
}

}  // namespace

TEST_CASE("models: gradient check of L_total with every term and fusion against finite differences") {
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::E2E, 2) < 1e-6);
}

TEST_CASE("models: gradient check of L_total without fusion on Euclidean features and of each stage loss") {
  CHECK(check_model(tiny_config(false, FeatureKind::Euclidean), Stage::E2E, 2) < 1e-6);
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::Id, 2) < 1e-6);
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::Exp, 1) < 1e-6);
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::Fusion, 2) < 1e-6);
  auto ae = tiny_config(false, FeatureKind::Euclidean);
  ae.variant = Variant::BranchVae;
  ae.latent_ae = 4;
  CHECK(check_model(ae, Stage::AE, 2) < 1e-6);
}

TEST_CASE("models: gradient check of COMA's autoencoder (ChebConv, ReLU, pooling both ways, dense code)") {
  ModelConfig c;
  c.variant = Variant::Coma;
  c.features = FeatureKind::Euclidean;
  c.fusion = false;
  c.coma_filters = {3, 4};
  c.cheb_order = 6;
  c.latent_ae = 3;
  CHECK(check_model(c, Stage::AE, 2) < 1e-6);
  c.cheb_order = 2;
  CHECK(check_model(c, Stage::AE, 3) < 1e-6);
}

TEST_CASE("models: gradient check of L_total with every L1 term in raw feature units") {
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::E2E, 2, true) < 1e-6);
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::Id, 2, true) < 1e-6);
}

TEST_CASE("models: gradient check of every stage's loss with its vertex term through the DR decode") {
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::Id, 2, false, 0.7) < 1e-6);
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::Exp, 2, false, 0.7) < 1e-6);
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::Fusion, 2, false, 0.7) < 1e-6);
  CHECK(check_model(tiny_config(true, FeatureKind::DR), Stage::E2E, 2, true, 0.7) < 1e-6);
}

TEST_CASE("models: parameters are named and laid out in one arena") {
  auto g = test::grid_mesh(4, 4);
  DrNet<float> net(tiny_config(true, FeatureKind::DR), make_cheb_graph<float>(16, g.F));
  auto& s = net.store();
  CHECK_NOTHROW(s.index("id.enc.cheb0.theta"));
  CHECK_NOTHROW(s.index("exp.enc.logvar.weight"));
  CHECK_NOTHROW(s.index("exp.dec.dense1.bias"));
  CHECK(s.var("fusion.cheb0.bias").shape() == ag::Shape{16, 1});     // per-vertex bias in the fusion net
  CHECK(s.var("id.enc.cheb0.bias").shape() == ag::Shape{3});         // per-channel elsewhere
  CHECK(s.var("id.enc.cheb0.theta").shape() == ag::Shape{27, 3});    // K = 3 blocks of 9 inputs
  CHECK(s.var("exp.enc.dense.weight").shape() == ag::Shape{16, 5});  // flatten V x 1 for the expression branch
  CHECK(s.arena_size() >= s.num_parameters());
}

TEST_CASE("models: set_loss_scale multiplies feature i's L1 difference by scale[i]") {
  auto g = test::grid_mesh(4, 4);
  const ModelConfig cfg = tiny_config(true, FeatureKind::DR);
  DrNet<double> net(cfg, make_cheb_graph<double>(16, g.F));
  const int64_t V = 16, d = cfg.feature_dim();
  ag::Rng rng(3);
  Batch<double> b;  // no eps: z = mu, so every evaluation is the same
  b.G = rand_features({2, V, d}, rng);
  b.G_id = rand_features({2, V, d}, rng);
  b.G_exp = rand_features({2, V, d}, rng);
  const auto mean_face = rand_features({2, V, d}, rng);
  auto rec = [&] { return net.losses(Stage::E2E, b, mean_face).L_rec.value()[0]; };
  const double plain = rec();
  CHECK(!net.loss_scaled());
  net.set_loss_scale(ag::Tensor<double>::from({V, d}, std::vector<double>(size_t(V * d), 2.0)));
  CHECK(net.loss_scaled());
  CHECK(rec() == 2 * plain);  // doubling is exact
  // The first half of the features and the second half add up to the unscaled loss.
  std::vector<double> first(size_t(V * d), 0.0), second(size_t(V * d), 1.0);
  std::fill(first.begin(), first.begin() + V * d / 2, 1.0);
  std::fill(second.begin(), second.begin() + V * d / 2, 0.0);
  net.set_loss_scale(ag::Tensor<double>::from({V * d}, first));
  const double a = rec();
  net.set_loss_scale(ag::Tensor<double>::from({V * d}, second));
  const double c = rec();
  CHECK(a > 0.1 * plain);
  CHECK(c > 0.1 * plain);
  CHECK(a + c == doctest::Approx(plain).epsilon(1e-12));
  CHECK_THROWS_WITH_AS(net.set_loss_scale(ag::Tensor<double>()), doctest::Contains("empty scale"), mg::Error);
}
