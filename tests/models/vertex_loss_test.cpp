// The stages' vertex term (train.stages.<stage>.vertex_loss, docs/model.md "Vertex loss"): its
// value against a plain reference (denormalise, decode each mesh with DrDecoder::decode, mean
// |difference|), how it enters L_total and the validation objective, and its configuration errors.
// Its gradient is checked with the other losses' (dr_net_gradcheck_test.cpp).
#include <doctest/doctest.h>

#include <cmath>
#include <memory>

#include "autograd/base/error.hpp"
#include "mesh/dr_decode.hpp"
#include "models/net/cheb_graph.hpp"
#include "models/net/dr_net.hpp"
#include "models/train/train.hpp"
#include "models/train/run_log.hpp"
#include "tests/models/grid_fixture.hpp"
#include "tests/models/train_fixture.hpp"

using namespace mg;
using namespace mg::model;

namespace {

// The plain reference: mean over meshes, vertices and coordinates of |decode(a·s + c) − decode(b·s + c)|.
double reference_vertex_l1(const mesh::DrDecoder& dec, const ag::Tensor<double>& a, const ag::Tensor<double>& b,
                           const std::vector<double>& s, const std::vector<double>& c) {
  const int64_t B = a.shape()[0], V = a.shape()[1];
  mesh::DecodeOptions plain;
  plain.iterations = 0;
  double sum = 0;
  for (int64_t k = 0; k < B; ++k) {
    mesh::Features fa(V, 9), fb(V, 9);
    for (int64_t i = 0; i < V * 9; ++i) {
      fa(i / 9, i % 9) = a[k * V * 9 + i] * s[size_t(i)] + c[size_t(i)];
      fb(i / 9, i % 9) = b[k * V * 9 + i] * s[size_t(i)] + c[size_t(i)];
    }
    sum += (dec.decode(fa, plain) - dec.decode(fb, plain)).cwiseAbs().sum();
  }
  return sum / double(B * V * 3);
}

}  // namespace

TEST_CASE("vertex loss: L_vertices is the mean decoded-vertex distance and adds w times itself to L_total") {
  auto g = test::grid_mesh(4, 4);
  const int64_t V = 16, d = 9;
  auto dec = std::make_shared<const mesh::DrDecoder>(mesh::make_dr_reference(g.V, g.F));
  ag::Rng rng(11);
  const auto s = ag::rand_uniform<double>({V * d}, 0.02, 0.15, rng),
             c = ag::rand_uniform<double>({V * d}, -0.05, 0.05, rng);
  const std::vector<double> scale(s.data(), s.data() + V * d), centre(c.data(), c.data() + V * d);
  Batch<double> b;  // no eps: z = mu, so predict() gives the stage's outputs
  b.G = ag::rand_uniform<double>({3, V, d}, -0.8, 0.8, rng);
  b.G_id = ag::rand_uniform<double>({3, V, d}, -0.8, 0.8, rng);
  b.G_exp = ag::rand_uniform<double>({3, V, d}, -0.8, 0.8, rng);
  const auto mean = ag::rand_uniform<double>({3, V, d}, -0.8, 0.8, rng);
  auto graph = make_cheb_graph<double>(int(V), g.F);

  DrNet<double> plain(test::tiny_grid_model(), graph);
  TrainConfig tc;
  const double w = 0.4;
  for (const char* st : {"id", "exp", "fusion", "e2e"}) tc.stages[st].vertex_loss = w;
  DrNet<double> net(test::tiny_grid_model(), graph, tc);
  CHECK(net.vertex_loss());
  CHECK(net.vertex_weight(Stage::Id) == w);
  CHECK_FALSE(plain.vertex_loss());
  // Without the map to positions the stage names the key it needs.
  CHECK_THROWS_WITH_AS(net.losses(Stage::Id, b, mean), doctest::Contains("train.stages.id.vertex_loss"), mg::Error);
  net.set_positions(std::make_shared<const DecodedPositions<double>>(dec, scale, centre));

  const auto p = net.predict(b.G, mean);
  struct Case {
    Stage stage;
    double expected;
  };
  const double id = reference_vertex_l1(*dec, p.G_id_hat, b.G_id, scale, centre);
  const double ex = reference_vertex_l1(*dec, p.G_exp_hat, b.G_exp, scale, centre);
  const double rec = reference_vertex_l1(*dec, p.G_hat, b.G, scale, centre);
  for (const Case& k :
       {Case{Stage::Id, id}, Case{Stage::Exp, ex}, Case{Stage::Fusion, rec}, Case{Stage::E2E, id + ex + rec}}) {
    CAPTURE(stage_name(k.stage));
    const auto L = net.losses(k.stage, b, mean), L0 = plain.losses(k.stage, b, mean);
    REQUIRE(L.L_vertices.defined());
    CHECK_FALSE(L0.L_vertices.defined());
    CHECK(k.expected > 1e-3);
    CHECK(L.L_vertices.value()[0] == doctest::Approx(k.expected).epsilon(1e-12));
    CHECK(L.L_total.value()[0] == doctest::Approx(L0.L_total.value()[0] + w * k.expected).epsilon(1e-12));
  }
  // A NaN in the input gives a non-finite objective, for the trainer's on_nonfinite rule, not the
  // decoder's own error.
  Batch<double> bad = b;
  bad.G_id[5] = std::nan("");
  for (Stage st : {Stage::Id, Stage::E2E}) {
    Losses<double> L;
    REQUIRE_NOTHROW(L = net.losses(st, bad, mean));
    CHECK(std::isnan(L.L_vertices.value()[0]));
    CHECK_FALSE(std::isfinite(L.L_total.value()[0]));
    ag::clear_tape<double>();
  }
  // A feature map of the wrong size is refused by name.
  CHECK_THROWS_WITH_AS(DecodedPositions<double>(dec, std::vector<double>(9, 1.0), std::vector<double>(9, 0.0)),
                       doctest::Contains("expected V·9"), mg::Error);
}

TEST_CASE("vertex loss: configured per stage, written back only when on, and refused by name when wrong") {
  nlohmann::json j = test::tiny_config(1);
  j["train"]["stages"]["id"]["vertex_loss"] = 0.05;
  const Config c = parse_config(j, "vl.json");
  CHECK(c.train.stages.at("id").vertex_loss == 0.05);
  CHECK(c.train.stages.at("e2e").vertex_loss == 0);
  const nlohmann::json back = to_json(c);
  CHECK(back["train"]["stages"]["id"]["vertex_loss"] == 0.05);
  CHECK_FALSE(back["train"]["stages"]["e2e"].contains("vertex_loss"));  // configs without it keep their text
  CHECK(parse_config(back, "again.json").train.stages.at("id").vertex_loss == 0.05);

  nlohmann::json bad = test::tiny_config(1);
  bad["train"]["stages"]["fusion"]["vertex_loss"] = -0.1;
  CHECK_THROWS_WITH_AS(parse_config(bad, "vl.json"), doctest::Contains("train.stages.fusion.vertex_loss"), UsageError);
  nlohmann::json euclid = test::tiny_config(1, "euclidean");
  euclid["train"]["stages"]["id"]["vertex_loss"] = 0.1;
  CHECK_THROWS_WITH_AS(parse_config(euclid, "vl.json"), doctest::Contains("euclidean"), UsageError);
}

TEST_CASE("vertex loss: training logs L_vertices and selects the best epoch on L_id + w L_vertices") {
  nlohmann::json j = test::tiny_config(3);
  const double w = 0.2;
  j["train"]["stages"]["id"]["vertex_loss"] = w;
  TrainOptions o;
  o.prep = test::tiny_prep();
  o.config_path = test::write_config(j, "vertex_loss.json");
  o.out = test::models_tmp() + "/run_vertex_loss";
  o.stage = "id";
  o.quiet = true;
  train(o);
  const std::vector<LogRecord> log = read_log(o.out + "/id/log.jsonl");
  REQUIRE(log.size() == 3);
  double first = 0, last = 0;
  for (const LogRecord& r : log) {
    const auto& tr = r.json["train"];
    const auto& val = r.json["val"];
    REQUIRE(tr.contains("L_vertices"));
    REQUIRE(val.contains("L_vertices"));
    CHECK(val["L_vertices"].get<double>() > 0);
    CHECK(val["objective"].get<double>() ==
          doctest::Approx(val["L_id"].get<double>() + w * val["L_vertices"].get<double>()).epsilon(1e-12));
    if (first == 0) first = tr["L_vertices"].get<double>();
    last = tr["L_vertices"].get<double>();
  }
  MESSAGE("train L_vertices " << first << " -> " << last << " mm");
  CHECK(last < first);
}
