// Table 2's machinery through the real CLI, on COMA-style sequences (3 subjects x 3 sequences x 4
// frames at 300 vertices): prepare --test-expressions holds one sequence out of every subject
// (statistics from the training meshes only, the identity mesh never a test mesh), training
// validates on the last training sequence instead of an identity, the baselines' training tensor
// is every subject's neutral and training meshes, and `meshgrad crossval` pools the folds' evals
// into what the folds' own numbers give. Bad folds are refused by name, writing nothing.
#include <doctest/doctest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>

#include "autograd/base/read_file.hpp"
#include "mesh/metrics.hpp"
#include "models/eval/evaluate.hpp"
#include "models/train/train.hpp"
#include "models/train/train_stage.hpp"
#include "tests/models/train_fixture.hpp"

using namespace mg;
namespace fs = std::filesystem;

namespace crossval_test {

const std::vector<std::string> kSequences = {"bareteeth", "cheeks_in", "eyebrow"};

int exit_code(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

const std::string& coma_root() {
  static const std::string d = [] {
    const std::string out = test::models_tmp() + "/cv-data";
    REQUIRE_MESSAGE(test::run_cli("synth --layout coma --out " + out +
                                  " --identities 3 --expressions 3 --frames 4 --vertices 300 --seed 2 --quiet") == 0,
                    test::cli_log());
    return out;
  }();
  return d;
}

// PREP of the fold holding out `seq` (made once per sequence).
std::string fold_prep(const std::string& seq) {
  const std::string out = test::models_tmp() + "/cv-prep-" + seq;
  if (!fs::exists(out + "/manifest.json"))
    REQUIRE_MESSAGE(test::run_cli("prepare --data " + coma_root() + " --layout coma --out " + out +
                                  " --test-expressions " + seq + " --augment 4 --quiet") == 0,
                    test::cli_log());
  return out;
}

// The fold's eval folder: a 1-epoch tiny network, the linear composite and the FLAME-style model at 2 + 2.
std::string fold_eval(const std::string& seq) {
  const std::string base = test::models_tmp() + "/cv-fold-" + seq;
  if (fs::exists(base + "/eval/metrics.json")) return base + "/eval";
  const std::string c = test::write_config(test::tiny_config(1), "cv-" + seq + ".json");
  REQUIRE_MESSAGE(
      test::run_cli("train --prep " + fold_prep(seq) + " --config " + c + " --out " + base + "/run --quiet") == 0,
      test::cli_log());
  REQUIRE_MESSAGE(test::run_cli("eval --run " + base + "/run --baselines linear,flame --baseline-ranks 2,2 --out " + base +
                                "/eval --quiet") == 0,
                  test::cli_log());
  return base + "/eval";
}

nlohmann::json read_json(const std::string& path) { return nlohmann::json::parse(read_file(path)); }

}  // namespace crossval_test

TEST_CASE("crossval: an expression split tests one sequence of every subject and never trains on it") {
  using namespace crossval_test;
  const auto prep = data::PreparedData::open(fold_prep("bareteeth"));  // the first sequence: the neutral moves
  REQUIRE(prep.expression_names() == kSequences);
  CHECK(prep.test_expressions() == std::vector<int>{0});
  CHECK(prep.train_identities() == std::vector<int>{0, 1, 2});
  CHECK(prep.test_identities() == std::vector<int>{0, 1, 2});
  REQUIRE(prep.test_meshes().size() == 3 * 4);
  CHECK(prep.train_meshes().size() == 3 * 2 * 4);
  for (int k : prep.test_meshes()) CHECK(prep.mesh_expression(k) == 0);
  for (int k : prep.train_meshes()) CHECK(prep.mesh_expression(k) != 0);
  // The identity mesh is the first frame of the first TRAINING sequence, so a training mesh.
  for (int i = 0; i < 3; ++i) {
    CHECK(prep.mesh_expression(prep.identity_mesh(i)) == 1);
    CHECK(!prep.is_test_mesh(prep.identity_mesh(i)));
  }
  // The statistics are exactly the min / max over the training meshes, their targets (each its
  // own residual), the mean face and the augmented identities: no test mesh enters.
  const size_t row = size_t(prep.vertices()) * 9;
  std::vector<double> lo(row, 1e300), hi(row, -1e300);
  auto extend = [&](const float* g) {
    for (size_t d = 0; d < row; ++d) lo[d] = std::min(lo[d], double(g[d])), hi[d] = std::max(hi[d], double(g[d]));
  };
  for (int k : prep.train_meshes()) extend(prep.G(k)), extend(prep.G_exp(k));
  extend(prep.G_mean());
  for (int n = 0; n < prep.augmented(); ++n) extend(prep.G_aug(n));
  CHECK(lo == prep.normalisation().min);
  CHECK(hi == prep.normalisation().max);
  const auto manifest = read_json(fold_prep("bareteeth") + "/manifest.json");
  CHECK(manifest.at("split").at("test_expressions") == std::vector<std::string>{"bareteeth"});
  // eval --identities train has no meaning here: every identity already trains.
  CHECK_THROWS_AS(prep.with_test_identities({0}), UsageError);
}

TEST_CASE("crossval: training validates on the last training sequence, the baselines see every subject") {
  using namespace crossval_test;
  const auto prep = data::PreparedData::open(fold_prep("cheeks_in"));
  const model::ValidationSplit v = model::validation_split(prep, 0.05);
  CHECK(v.identities.empty());
  CHECK(v.expressions == std::vector<int>{2});  // eyebrow: the last of bareteeth, eyebrow
  const model::StageSamples s = model::stage_samples(prep, v.identities, false, v.expressions);
  CHECK(s.train.size() == 3 * 4);
  CHECK(s.validation.size() == 3 * 4);
  for (auto& x : s.train) CHECK(prep.mesh_expression(x.index) == 0);
  for (auto& x : s.validation) CHECK(prep.mesh_expression(x.index) == 2);
  // An identity split keeps its validation identities.
  CHECK(model::validation_split(data::PreparedData::open(test::tiny_prep()), 0.1).expressions.empty());
  CHECK(eval::baseline_identities(prep, 0.05) == std::vector<int>{0, 1, 2});
  // The baselines' tensor: per subject its neutral, then its other training meshes.
  const Eigen::MatrixXd T = eval::training_tensor(prep, {0, 1, 2});
  const int E = eval::tensor_expressions(T, 3);
  CHECK(E == 2 * 4 - 0);  // 8 training frames, the neutral among them
  for (int i = 0; i < 3; ++i) {
    const mesh::Vertices n = prep.mesh(prep.identity_mesh(i));
    CHECK((T.col(i * E) - Eigen::Map<const Eigen::VectorXd>(n.data(), n.size())).norm() == 0.0);
  }
}

TEST_CASE("crossval: the pooled table is the folds' own per-mesh numbers, with subject intervals") {
  using namespace crossval_test;
  const std::string a = fold_eval("bareteeth"), b = fold_eval("eyebrow");
  const std::string out = test::models_tmp() + "/cv-report";
  REQUIRE_MESSAGE(test::run_cli("crossval --fold " + a + " --fold " + b + " --out " + out) == 0, test::cli_log());
  const auto t = read_json(out + "/table2.json");
  CHECK(fs::file_size(out + "/table2_folds.png") > 1000);
  const std::string md = read_file(out + "/table2.md");
  CHECK(md.find("| Ours |") != std::string::npos);
  // The baselines at the ranks asked for, fitted on every subject's training meshes of the fold.
  CHECK(md.find("| Linear composite (2 x 2) |") != std::string::npos);
  CHECK(md.find("| FLAME-style (trained here) (2 x 2) |") != std::string::npos);
  CHECK(md.find("| bareteeth | 12 |") != std::string::npos);
  REQUIRE(t.at("folds").size() == 2);
  CHECK(t.at("subjects") == 3);
  const auto ma = read_json(a + "/metrics.json"), mb = read_json(b + "/metrics.json");
  for (size_t m = 0; m < ma.at("methods").size(); ++m) {
    const std::string label = ma.at("methods")[m].at("label");
    std::vector<double> v;
    for (const auto* mm : {&ma, &mb})
      for (auto& x : mm->at("methods")[m].at("centroid").at("E_avd").at("values")) v.push_back(x.get<double>());
    const auto& p = t.at("pooled").at(label);
    CHECK(p.at("meshes") == 24);
    CHECK(p.at("mean").get<double>() == doctest::Approx(mesh::mean_of(v)).epsilon(1e-12));
    CHECK(p.at("median").get<double>() == doctest::Approx(mesh::median_of(v)).epsilon(1e-12));
    CHECK(p.at("ci95_mean")[0].get<double>() <= p.at("mean").get<double>());
    CHECK(p.at("ci95_mean")[1].get<double>() >= p.at("mean").get<double>());
    CHECK(p.at("ci95_median")[0].get<double>() <= p.at("ci95_median")[1].get<double>());
    CHECK(t.at("folds")[0].at("methods").at(label).at("mean") == ma.at("methods")[m].at("centroid").at("E_avd").at("mean"));
  }
  // The same folds again give the same bytes.
  const std::string again = test::models_tmp() + "/cv-report-again";
  REQUIRE(test::run_cli("crossval --fold " + a + " --fold " + b + " --out " + again + " --quiet") == 0);
  CHECK(read_file(again + "/table2.json") == read_file(out + "/table2.json"));
}

TEST_CASE("crossval: bad folds and bad splits are refused by name, and nothing is written") {
  using namespace crossval_test;
  const std::string a = fold_eval("bareteeth");
  auto refused = [](const std::string& args, int code, const std::string& says, const std::string& out) {
    CHECK(exit_code(test::run_cli(args)) == code);
    CHECK_MESSAGE(test::cli_log().find(says) != std::string::npos, test::cli_log());
    CHECK(!fs::exists(out));
  };
  const std::string out = test::models_tmp() + "/cv-bad-report";
  refused("crossval --fold " + a + " --fold " + a + " --out " + out, 1, "as an earlier fold does", out);
  refused("crossval --fold " + test::models_tmp() + "/nowhere --out " + out, 1, "nowhere: no metrics.json", out);
  // A fold of an identity split (the eval fixture's kind of prep).
  const std::string idfold = test::models_tmp() + "/cv-identity-fold";
  const std::string c = test::write_config(test::tiny_config(1), "cv-identity.json");
  REQUIRE(test::run_cli("train --prep " + test::tiny_prep() + " --config " + c + " --out " + idfold + "/run --quiet") == 0);
  REQUIRE(test::run_cli("eval --run " + idfold + "/run --baselines none --out " + idfold + "/eval --quiet") == 0);
  refused("crossval --fold " + idfold + "/eval --out " + out, 1, "a fold holds out one sequence", out);
  // A fold whose metrics do not cover its test meshes.
  const std::string cut = test::models_tmp() + "/cv-cut";
  fs::create_directories(cut);
  auto m = read_json(a + "/metrics.json");
  m["methods"][0]["centroid"]["E_avd"]["values"].erase(0);
  std::ofstream(cut + "/metrics.json") << m.dump();
  refused("crossval --fold " + cut + " --out " + out, 1, "E_avd values for 12 test meshes", out);
  refused("crossval --out " + out, 2, "at least one fold", out);
  // prepare: an unknown sequence, all sequences, an fwh layout, two splits at once.
  const std::string p = test::models_tmp() + "/cv-bad-prep";
  const std::string base = "prepare --data " + coma_root() + " --layout coma --out " + p + " --quiet ";
  refused(base + "--test-expressions nope", 2, "names 'nope', not a sequence", p);
  refused(base + "--test-expressions bareteeth,cheeks_in,eyebrow", 2, "at least one must train", p);
  refused(base + "--test-expressions eyebrow --test-identities 1", 2, "two different splits", p);
  refused(base + "--test-expressions eyebrow --coma-neutral FaceTalk_170725_00137_TA=eyebrow/eyebrow.000001", 2,
          "is in a test sequence", p);
  refused("prepare --data " + coma_root() + " --layout fwh --out " + p + " --test-expressions eyebrow --quiet", 2,
          "needs --layout coma", p);
}
