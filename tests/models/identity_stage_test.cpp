// The fusion output's −Ḡ offset, the identity stage's augmented expressions (both offsets), and the per-module
// weight decay of the training configuration (docs/model.md "Fusion output", "Identity stage",
// "Weight decay").
#include <doctest/doctest.h>

#include <algorithm>
#include <set>

#include "models/net/cheb_graph.hpp"
#include "models/net/dr_net.hpp"
#include "models/train/train.hpp"
#include "models/train/train_stage.hpp"
#include "tests/models/grid_fixture.hpp"
#include "tests/models/train_fixture.hpp"

using namespace mg;
using namespace mg::model;

TEST_CASE("models: with a zero fusion residual the fusion output is exactly the w/o-fusion composite") {
  ModelConfig c = test::tiny_grid_model();
  auto g = test::grid_mesh(4, 4);
  auto graph = make_cheb_graph<double>(16, g.F);
  DrNet<double> with(c, graph);
  c.fusion = false;
  DrNet<double> without(c, graph);
  // Same branches in both (same init seed and layer order); the fusion net's last ChebConv zeroed,
  // so tanh(0) = 0 is its whole residual.
  for (auto& e : without.store().entries()) {
    auto src = with.store().var(e.name).value();
    std::copy(src.data(), src.data() + e.numel, without.store().values() + e.offset);
  }
  const std::string last = "fusion.cheb3";
  for (const char* part : {".theta", ".bias"}) {
    auto& e = with.store().entries()[with.store().index(last + part)];
    std::fill(with.store().values() + e.offset, with.store().values() + e.offset + e.numel, 0.0);
  }
  ag::Rng rng(3);
  auto G = ag::rand_uniform<double>({2, 16, 9}, -0.8, 0.8, rng);
  auto mean = ag::rand_uniform<double>({2, 16, 9}, -0.8, 0.8, rng);
  auto a = with.predict(G, mean), b = without.predict(G, mean);
  REQUIRE(a.G_hat.numel() == b.G_hat.numel());
  CHECK(std::equal(a.G_hat.data(), a.G_hat.data() + a.G_hat.numel(), b.G_hat.data()));
  // And the composite is Ĝ_id + Ĝ_exp − Ḡ, not Ĝ_id + Ĝ_exp: the offset is really there.
  double offset = 0;
  for (int64_t i = 0; i < a.G_hat.numel(); ++i)
    offset = std::max(offset, std::abs(a.G_hat[i] - (a.G_id_hat[i] + a.G_exp_hat[i] - mean[i])));
  CHECK(offset < 1e-15);
}

TEST_CASE("models: augmented identities are shown with a training expression and their neutral as target") {
  const data::PreparedData prep = data::PreparedData::open(test::tiny_prep());
  REQUIRE(prep.augmented() == 8);
  const FeatureSource src(prep, FeatureKind::DR);
  const auto val = validation_identities(prep.train_identities(), 0.1);
  const StageSamples s = stage_samples(prep, val, true);
  ag::Rng r1(11), r2(11);
  const auto a = with_augmented_expressions(s.train, r1), b = with_augmented_expressions(s.train, r2);
  std::set<int> train_meshes, drawn;
  for (auto& x : s.train)
    if (!x.augmented) train_meshes.insert(x.index);
  size_t augmented = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].expression == b[i].expression);  // the same stream draws the same expressions
    if (!a[i].augmented) {
      CHECK(a[i].expression == -1);
      continue;
    }
    ++augmented;
    CHECK(train_meshes.count(a[i].expression) == 1);  // a training mesh of a non-validation identity
    drawn.insert(a[i].expression);
  }
  CHECK(augmented == 8);
  CHECK(drawn.size() > 1);

  // Packed: G = G_aug + G_exp(k) − Ḡ (normalised), G_id = G_aug, G_exp = G_exp(k).
  std::vector<size_t> order;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].augmented) order.push_back(i);
  Batch<float> batch;
  pack_batch(src, a, order, 0, 2, batch);
  const int64_t row = src.row();
  std::vector<float> aug(static_cast<size_t>(row)), ex(aug.size()), mean(aug.size());
  src.G_mean(mean.data());
  double worst = 0, moved = 0;
  for (size_t i = 0; i < 2; ++i) {
    const Sample& smp = a[order[i]];
    src.G_aug(smp.index, aug.data());
    src.G_exp(smp.expression, ex.data());
    for (int64_t v = 0; v < row; ++v) {
      const int64_t k = int64_t(i) * row + v;
      CHECK(batch.G_id[k] == aug[size_t(v)]);
      CHECK(batch.G_exp[k] == ex[size_t(v)]);
      worst = std::max(worst, double(std::abs(batch.G[k] - (aug[size_t(v)] + (ex[size_t(v)] - mean[size_t(v)])))));
      moved = std::max(moved, double(std::abs(batch.G[k] - batch.G_id[k])));
    }
  }
  CHECK(worst == 0.0);
  CHECK(moved > 0.01);  // the input really carries an expression
}

TEST_CASE("models: with own-neutral offsets an augmented identity carries a training mesh's offset from its neutral") {
  const data::PreparedData prep = data::PreparedData::open(test::tiny_prep());
  const FeatureSource src(prep, FeatureKind::DR);
  const StageSamples s = stage_samples(prep, validation_identities(prep.train_identities(), 0.1), true);
  ag::Rng r1(11), r2(11);
  const auto mean_face = with_augmented_expressions(s.train, r1), own = with_augmented_expressions(s.train, r2, true);
  std::vector<size_t> order;
  for (size_t i = 0; i < own.size(); ++i) {
    CHECK(own[i].expression == mean_face[i].expression);  // the same draws, only the offset differs
    CHECK(own[i].own_offset == own[i].augmented);
    if (own[i].augmented && prep.mesh_expression(own[i].expression) != 0) order.push_back(i);
  }
  REQUIRE(order.size() >= 2);
  Batch<float> batch;
  pack_batch(src, own, order, 0, 2, batch);
  const int64_t row = src.row();
  const size_t n = static_cast<size_t>(row);
  std::vector<float> aug(n), g(n), gid(n), ex(n), mean(n);
  src.G_mean(mean.data());
  double worst = 0, apart = 0;
  for (size_t i = 0; i < 2; ++i) {
    const Sample& smp = own[order[i]];
    src.G_aug(smp.index, aug.data());
    src.G(smp.expression, g.data());
    src.G_id(smp.expression, gid.data());
    src.G_exp(smp.expression, ex.data());
    for (int64_t v = 0; v < row; ++v) {
      const int64_t k = int64_t(i) * row + v;
      const size_t u = size_t(v);
      CHECK(batch.G_id[k] == aug[u]);  // target: the augmented neutral
      CHECK(batch.G_exp[k] == ex[u]);  // the expression target is the drawn mesh's, as with mean-face offsets
      worst = std::max(worst, double(std::abs(batch.G[k] - (aug[u] + (g[u] - gid[u])))));
      apart = std::max(apart, double(std::abs(batch.G[k] - (aug[u] + (ex[u] - mean[u])))));
    }
  }
  CHECK(worst == 0.0);
  CHECK(apart > 1e-3);  // a performer's own offset is not its expression's offset on the mean face
}

TEST_CASE("models: weight decay, augmented stages and loss units are configured, and name the key when wrong") {
  auto j = test::tiny_config(1);
  j["train"]["stages"]["e2e"]["weight_decay"] = {{"id", 3e-5}, {"exp", 1e-6}, {"fusion", 1e-5}};
  const Config c = parse_config(j, "wd.json");
  CHECK(c.train.stages.at("e2e").weight_decay.at("id") == 3e-5);
  CHECK(c.train.stages.at("e2e").weight_decay.at("fusion") == 1e-5);
  CHECK(c.train.stages.at("id").weight_decay.empty());
  CHECK(parse_config(to_json(c), "again.json").train.stages.at("e2e").weight_decay ==
        c.train.stages.at("e2e").weight_decay);
  CHECK(c.train.augmented_expressions);
  j["train"]["augmented_expressions"] = false;
  CHECK_FALSE(parse_config(j, "wd.json").train.augmented_expressions);
  CHECK_FALSE(c.train.augmented_offset_own);
  j["train"]["augmented_expression_offset"] = "own_neutral";
  CHECK(parse_config(to_json(parse_config(j, "wd.json")), "again.json").train.augmented_offset_own);
  j["train"].erase("augmented_expression_offset");

  CHECK(c.train.augmented == std::vector<std::string>{"id"});
  j["train"]["augmented"] = {"id", "e2e"};
  CHECK(parse_config(j, "wd.json").train.augmented == std::vector<std::string>{"id", "e2e"});
  j["train"]["augmented"] = false;
  CHECK(parse_config(j, "wd.json").train.augmented.empty());

  auto bad = test::tiny_config(1, "dr", false);
  bad["train"]["augmented"] = {"id", "fusion"};  // a stage this model does not have
  CHECK_THROWS_WITH_AS(parse_config(bad, "wd.json"), doctest::Contains("train.augmented"), UsageError);
  bad = test::tiny_config(1, "dr", false);
  bad["train"]["stages"]["id"]["weight_decay"] = {{"fusion", 1e-5}};  // no fusion net in this model
  CHECK_THROWS_WITH_AS(parse_config(bad, "wd.json"), doctest::Contains("train.stages.id.weight_decay.fusion"),
                       UsageError);
  CHECK_FALSE(c.train.raw_loss);
  j["train"]["loss_units"] = "raw";
  CHECK(parse_config(to_json(parse_config(j, "wd.json")), "again.json").train.raw_loss);
  bad = test::tiny_config(1);
  bad["train"]["loss_units"] = "mm";
  CHECK_THROWS_WITH_AS(parse_config(bad, "wd.json"), doctest::Contains("train.loss_units"), UsageError);
  bad = test::tiny_config(1);
  bad["train"]["augmented_expression_offset"] = "own";
  CHECK_THROWS_WITH_AS(parse_config(bad, "wd.json"), doctest::Contains("train.augmented_expression_offset"),
                       UsageError);
  bad = test::tiny_config(1);
  bad["train"]["stages"]["id"]["weight_decay"] = {{"id", -1e-5}};
  CHECK_THROWS_WITH_AS(parse_config(bad, "wd.json"), doctest::Contains("train.stages.id.weight_decay.id"), UsageError);
}
