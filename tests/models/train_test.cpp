// End-to-end staged training on a tiny prepared dataset, resume bit-identity, and what the
// trained model does with held-out meshes.
#include <doctest/doctest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "layers/checkpoint.hpp"
#include "mesh/io.hpp"
#include "mesh/metrics.hpp"
#include "models/net/cheb_graph.hpp"
#include "models/eval/evaluate.hpp"
#include "models/train/train.hpp"
#include "models/infer/trained_model.hpp"
#include "models/train/run_log.hpp"
#include "tests/models/train_fixture.hpp"

using namespace mg;
using namespace mg::model;
namespace fs = std::filesystem;

namespace {

// The log's records as the one reader sees them (models/train/run_log.hpp).
std::vector<nlohmann::json> log_json(const std::string& path) {
  std::vector<nlohmann::json> out;
  for (const LogRecord& r : read_log(path)) out.push_back(r.json);
  return out;
}

mesh::Vertices centered(mesh::Vertices V) {
  V.rowwise() -= V.colwise().mean();
  return V;
}
double avd(const mesh::Vertices& a, const mesh::Vertices& b) {
  return mesh::average_vertex_distance(centered(a), centered(b));
}

// The trained run of the first test, shared by the later ones.
const std::string& trained_run() {
  static const std::string run = [] {
    TrainOptions o;
    o.prep = test::tiny_prep();
    o.config_path = test::write_config(test::tiny_config(15), "e2e.json");
    o.out = test::models_tmp() + "/run";
    o.quiet = true;
    auto stages = train(o);
    REQUIRE(stages.size() == 4);
    return o.out;
  }();
  return run;
}

}  // namespace

TEST_CASE("models: all four stages train and every loss term falls and the run directory is complete") {
  const std::string run = trained_run();
  for (const char* f : {"config.json", "reference.obj", "norm_min.npy", "norm_max.npy", "final.safetensors"})
    CHECK_MESSAGE(fs::exists(run + "/" + f), f);
  // run.json records the prepared data, so eval needs no --prep.
  CHECK(fs::equivalent(eval::recorded_prep(run), test::tiny_prep()));
  // The term each stage trains, first epoch vs last (training mean over the epoch).
  const std::vector<std::pair<std::string, std::vector<std::string>>> falls = {{"id", {"L_id", "L_total"}},
                                                                               {"exp", {"L_exp", "L_total"}},
                                                                               {"fusion", {"L_rec"}},
                                                                               {"e2e", {"L_rec", "L_dis", "L_total"}}};
  for (auto& [stage, terms] : falls) {
    CHECK(fs::exists(run + "/" + stage + "/last.safetensors"));
    CHECK(fs::exists(run + "/" + stage + "/best.safetensors"));
    auto log = log_json(run + "/" + stage + "/log.jsonl");
    REQUIRE(log.size() == 15);
    for (int e = 0; e < 15; ++e) CHECK(log[size_t(e)]["epoch"] == e);
    for (auto& t : terms) {
      const double first = log.front()["train"][t], last = log.back()["train"][t];
      MESSAGE(stage << " " << t << ": " << first << " -> " << last);
      CHECK(last < first);
    }
    CHECK(log.back()["val"].contains("objective"));
    CHECK(log.back()["steps"].get<int>() > 0);
    CHECK(log.back()["step_seconds"].get<double>() > 0);
  }
  // e2e logs every term of eq. (6) separately.
  auto e2e = log_json(run + "/e2e/log.jsonl").back()["train"];
  for (const char* t : {"L_id", "L_id_kld", "L_exp", "L_exp_kld", "L_rec", "L_dis", "L_total"})
    CHECK_MESSAGE(e2e.contains(t), t);
  auto val = log_json(run + "/e2e/log.jsonl").back()["val"];
  CHECK(val.contains("L_rec_units"));
}

// The fixture has 14 identities: with fewer (8) the held-out reconstruction did not beat the mean face.
TEST_CASE("models: the identity branch removes expression and the model beats the mean face on held-out meshes") {
  const std::string run = trained_run();
  auto prep = data::PreparedData::open(test::tiny_prep());
  auto model = TrainedModel::open(run);
  REQUIRE(prep.test_identities().size() == 2);
  double in_gap = 0, id_gap = 0, rec = 0, mean_face = 0;
  int n = 0;
  for (int i : prep.test_identities()) {
    const int E = prep.expressions();
    const mesh::Vertices a = prep.mesh(i * E + 1), b = prep.mesh(i * E + 3);  // two expressions, one identity
    in_gap += avd(a, b);
    id_gap += avd(model.decode_identity(model.encode(a)), model.decode_identity(model.encode(b)));
    for (int j = 0; j < E; ++j) {
      const mesh::Vertices m = prep.mesh(i * E + j);
      rec += avd(model.reconstruct(m), m);
      mean_face += avd(prep.reference(), m);
      ++n;
    }
  }
  MESSAGE("identity outputs " << id_gap << " apart vs inputs " << in_gap << "; reconstruction " << rec / n
                              << " mm vs mean face " << mean_face / n << " mm");
  CHECK(id_gap < in_gap);
  CHECK(rec < mean_face);
}

TEST_CASE("models: a stage interrupted after epoch k and resumed is bit-identical to an uninterrupted run") {
  const std::string prep = test::tiny_prep(), root = test::models_tmp();
  auto full = test::tiny_config(4), part = test::tiny_config(2);
  TrainOptions a;
  a.prep = prep;
  a.quiet = true;
  a.config_path = test::write_config(full, "resume_full.json");
  a.out = root + "/resume_a";
  a.stage = "id";
  train(a);
  a.stage = "exp";
  train(a);

  TrainOptions b = a;
  b.out = root + "/resume_b";
  b.stage = "id";
  b.config_path = test::write_config(full, "resume_full.json");
  train(b);
  b.stage = "exp";
  b.config_path = test::write_config(part, "resume_part.json");
  train(b);  // "interrupted" after 2 epochs
  b.config_path = test::write_config(full, "resume_full.json");
  b.resume = true;
  train(b);

  auto prepd = data::PreparedData::open(prep);
  Config cfg = parse_config(full, "resume_full.json");
  auto graph = make_cheb_graph<float>(prepd.vertices(), prepd.faces());
  DrNet<float> na(cfg.model, graph), nb(cfg.model, graph);
  nn::Adam<float> adam_a(na.store(), {}), adam_b(nb.store(), {});
  nn::load_checkpoint(root + "/resume_a/exp/last.safetensors", na.store(), &adam_a);
  nn::load_checkpoint(root + "/resume_b/exp/last.safetensors", nb.store(), &adam_b);
  const int64_t n = na.store().arena_size();
  CHECK(std::memcmp(na.store().values(), nb.store().values(), size_t(n) * sizeof(float)) == 0);
  CHECK(std::memcmp(adam_a.v().data(), adam_b.v().data(), size_t(n) * sizeof(float)) == 0);
  CHECK(adam_a.steps() == adam_b.steps());
  auto la = log_json(root + "/resume_a/exp/log.jsonl"), lb = log_json(root + "/resume_b/exp/log.jsonl");
  REQUIRE(la.size() == 4);
  REQUIRE(lb.size() == 4);
  for (size_t e = 0; e < 4; ++e) CHECK(la[e]["train"] == lb[e]["train"]);
}

TEST_CASE("models: config errors name the key") {
  auto expect_error = [](nlohmann::json j, const std::string& key) {
    try {
      parse_config(j, "bad.json");
      FAIL("no error for " << key);
    } catch (const UsageError& e) {
      CHECK_MESSAGE(std::string(e.what()).find(key) != std::string::npos, e.what());
      CHECK(std::string(e.what()).find("bad.json") != std::string::npos);
    }
  };
  auto j = test::tiny_config(1);
  j["model"]["latnt_id"] = 3;
  expect_error(j, "model.latnt_id");
  j = test::tiny_config(1);
  j["model"]["latent_id"] = "fifty";
  expect_error(j, "model.latent_id");
  j = test::tiny_config(1);
  j["train"]["stages"]["e2e"]["lr"] = -1;
  expect_error(j, "train.stages.e2e.lr");
  j = test::tiny_config(1);
  j["train"]["on_nonfinite"] = "ignore";
  expect_error(j, "train.on_nonfinite");
  j = test::tiny_config(1, "dr", false);
  j["train"]["stages"]["fusion"] = {{"epochs", 1}};
  expect_error(j, "train.stages.fusion");
  j = test::tiny_config(1);
  j["model"]["features"] = "xyz";
  expect_error(j, "model.features");
  CHECK(parse_config(to_json(parse_config(test::tiny_config(3), "x")), "y").train.stages.at("e2e").epochs == 3);
}

TEST_CASE(
    "models: transfer and interpolate and encode and decode keep the reference topology and self-transfer returns the mesh") {
  const std::string run = trained_run(), root = test::models_tmp();
  auto model = TrainedModel::open(run);
  const std::string A = root + "/synth/Tester_13/Blendshape/shape_2.obj",
                    B = root + "/synth/Tester_14/Blendshape/shape_0.obj";
  const mesh::Mesh a = mesh::read_mesh(A);
  const mesh::Vertices rec = model.reconstruct(a.V);
  // transfer/interpolate encode source and target as one batch of 2, reconstruct() a batch of 1: the
  // float32 GEMMs then block their rows differently, and the last-bit differences come back through
  // the DR solve at about 1e-7 of the face's size (2.5e-6 on one machine, under 1e-6 on another).
  const double same = 1e-6 * (rec.colwise().maxCoeff() - rec.colwise().minCoeff()).norm();

  // A's own expression on A's own identity is A's reconstruction: close to A, closer than the mean face.
  REQUIRE(test::run_cli("transfer --run " + run + " --source " + A + " --target " + A + " --out " + root +
                        "/self.obj") == 0);
  const mesh::Mesh self = mesh::read_mesh(root + "/self.obj");
  CHECK(self.F == model.faces());
  CHECK(mesh::average_vertex_distance(self.V, rec) < same);
  CHECK(avd(self.V, a.V) < avd(model.reference(), a.V));

  REQUIRE(test::run_cli("transfer --run " + run + " --source " + A + " --target " + B + " --out " + root + "/ab.obj") ==
          0);
  const mesh::Mesh ab = mesh::read_mesh(root + "/ab.obj");
  CHECK(ab.F == model.faces());
  CHECK(avd(ab.V, self.V) > 0);  // another identity

  REQUIRE(test::run_cli("interpolate --run " + run + " --a " + A + " --b " + B + " --out " + root +
                        "/interp --steps 0.5") == 0);
  std::ifstream idx(root + "/interp/index.json");
  auto index = nlohmann::json::parse(idx);
  REQUIRE(index["cells"].size() == 9);
  for (auto& c : index["cells"])
    CHECK(mesh::read_mesh(root + "/interp/" + c["file"].get<std::string>()).F == model.faces());
  CHECK(mesh::average_vertex_distance(mesh::read_mesh(root + "/interp/id0_exp0.obj").V, rec) < same);
  // Identity from B, expression from A: the transfer.
  CHECK(mesh::average_vertex_distance(mesh::read_mesh(root + "/interp/id2_exp0.obj").V, ab.V) < 1e-6);

  REQUIRE(test::run_cli("encode --run " + run + " --mesh " + A + " --out " + root + "/codes.json") == 0);
  REQUIRE(test::run_cli("decode --run " + run + " --codes " + root + "/codes.json --out " + root + "/dec.obj") == 0);
  CHECK(mesh::average_vertex_distance(mesh::read_mesh(root + "/dec.obj").V, rec) < 1e-6);

  // A mesh of another topology: a clear error naming both files.
  const std::string other = std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face/neutral.obj";
  CHECK(test::run_cli("transfer --run " + run + " --source " + other + " --target " + B + " --out " + root +
                      "/x.obj") != 0);
  const std::string log = test::cli_log();
  CHECK_MESSAGE(log.find("neutral.obj") != std::string::npos, log);
  CHECK_MESSAGE(log.find("reference.obj") != std::string::npos, log);
}
