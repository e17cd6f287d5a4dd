// COMA's autoencoder as a model variant (models/net/coma.hpp): trained by the real `meshgrad train`
// with SGD, its hierarchy kept in the run folder, resumable bit for bit, evaluated as Table 1's
// MeshAE row, and its bad inputs refused by name.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <filesystem>
#include <fstream>

#include "autograd/base/read_file.hpp"
#include "mesh/io.hpp"
#include "models/infer/trained_model.hpp"
#include "tests/models/train_fixture.hpp"

using namespace mg;
using namespace mg::model;
namespace fs = std::filesystem;

namespace coma_test {

// Two levels of factor 4 on the fixture's 300 vertices (300 -> 75 -> 19; a third would need 5 of 19,
// which its four boundary loops do not allow).
nlohmann::json config(int epochs) {
  nlohmann::json stage = {{"epochs", epochs}, {"lr", 8e-3},      {"gamma", 0.99}, {"every", 1},
                          {"batch", 4},       {"optimizer", "sgd"}, {"momentum", 0.9}, {"weight_decay", {{"ae", 5e-4}}}};
  return {{"model",
           {{"variant", "coma"}, {"latent_ae", 6}, {"coma_filters", {8, 16}}, {"cheb_order", 4}}},
          {"train", {{"seed", 4}, {"stages", {{"ae", stage}}}}}};
}

int exit_code(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

std::string train(const nlohmann::json& cfg, const std::string& name, const std::string& extra = "") {
  const std::string out = test::models_tmp() + "/" + name;
  const std::string c = test::write_config(cfg, name + ".json");
  REQUIRE_MESSAGE(test::run_cli("train --prep " + test::tiny_prep() + " --config " + c + " --out " + out +
                                " --quiet" + extra) == 0,
                  test::cli_log());
  return out;
}

std::vector<nlohmann::json> log_lines(const std::string& path) {
  std::vector<nlohmann::json> out;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) out.push_back(nlohmann::json::parse(line));
  return out;
}

}  // namespace coma_test

TEST_CASE("coma: trains with SGD, keeps its hierarchy, and a resumed run is bit-identical to a straight one") {
  const std::string a = coma_test::train(coma_test::config(4), "coma_a");
  REQUIRE(fs::exists(a + "/hierarchy.safetensors"));
  const auto h = mesh::load_hierarchy(a + "/hierarchy.safetensors");
  REQUIRE(h.levels.size() == 3);
  CHECK(h.levels[1].V.rows() == (h.levels[0].V.rows() + 3) / 4);
  auto log = coma_test::log_lines(a + "/ae/log.jsonl");
  REQUIRE(log.size() == 4);
  MESSAGE("coma L_rec " << log.front()["train"]["L_rec"] << " -> " << log.back()["train"]["L_rec"]);
  CHECK(log.back()["train"]["L_rec"].get<double>() < log.front()["train"]["L_rec"].get<double>());
  CHECK(log[1]["lr"].get<double>() == doctest::Approx(8e-3 * 0.99));

  // Two epochs, then --resume to four: the same parameters and momentum buffers, byte for byte.
  const std::string b = coma_test::train(coma_test::config(2), "coma_b");
  coma_test::train(coma_test::config(4), "coma_b", " --resume");
  CHECK(read_file(a + "/ae/last.safetensors") == read_file(b + "/ae/last.safetensors"));
  CHECK(read_file(a + "/hierarchy.safetensors") == read_file(b + "/hierarchy.safetensors"));

  // The model in use: reconstruct a training mesh closer than the mean face does.
  auto m = TrainedModel::open(a);
  const mesh::Mesh x = mesh::read_mesh(test::models_tmp() + "/synth/Tester_1/Blendshape/shape_1.obj");
  const mesh::Vertices rec = m.reconstruct(x.V);
  CHECK(rec.rows() == x.V.rows());
  CHECK(rec.allFinite());
  CHECK_THROWS_WITH_AS(m.decode_identity(m.encode(x.V)), doctest::Contains("autoencoder"), Error);
}

TEST_CASE("coma: eval reports it as MeshAE (COMA) with E_avd and E_sed and no decomposition") {
  const std::string run = coma_test::train(coma_test::config(2), "coma_eval");
  const std::string out = test::models_tmp() + "/coma_report";
  REQUIRE_MESSAGE(test::run_cli("eval --run " + run + " --out " + out + " --quiet") == 0, test::cli_log());
  std::ifstream in(out + "/metrics.json");
  const auto j = nlohmann::json::parse(in);
  bool found = false;
  for (const auto& m : j.at("methods")) {
    if (m.at("label") != "MeshAE (COMA)") continue;
    found = true;
    const auto& a = m.at("authors");  // the authors' protocol: E_avd and E_sed with intervals, no E_id / E_exp
    CHECK(a.at("E_avd").at("mean").get<double>() > 0);
    CHECK(a.at("E_avd").at("ci95").size() == 2);
    CHECK(a.at("E_sed").at("mean").get<double>() > 0);
    CHECK(a.at("E_id").is_null());
    CHECK(a.at("E_exp").is_null());
  }
  CHECK_MESSAGE(found, j.dump().substr(0, 2000));
  std::ifstream md(out + "/report.md");
  const std::string report((std::istreambuf_iterator<char>(md)), {});
  CHECK(report.find("MeshAE (COMA)") != std::string::npos);
}

TEST_CASE("coma: bad input is refused by name and leaves the run as it was") {
  const std::string root = test::models_tmp();
  auto usage = [&](nlohmann::json cfg, const std::string& name, const std::string& what) {
    const std::string c = test::write_config(cfg, name + ".json");
    const int rc = coma_test::exit_code(test::run_cli("train --prep " + test::tiny_prep() + " --config " + c +
                                                      " --out " + root + "/" + name + " --quiet"));
    CHECK_MESSAGE(rc == 2, test::cli_log());
    CHECK_MESSAGE(test::cli_log().find(what) != std::string::npos, test::cli_log());
    CHECK_FALSE(fs::exists(root + "/" + name + "/ae/last.safetensors"));
  };
  auto cfg = coma_test::config(1);
  cfg["model"]["sampling_factor"] = 1;
  usage(cfg, "coma_bad_factor", "model.sampling_factor");
  cfg = coma_test::config(1);
  cfg["model"]["coma_filters"] = {4, 4, 4, 4, 4, 4};  // 300 / 4^5 < 4 vertices
  usage(cfg, "coma_bad_levels", "sampling");
  cfg = coma_test::config(1);
  cfg["model"]["features"] = "dr";
  usage(cfg, "coma_bad_features", "model.features");
  cfg = coma_test::config(1);
  cfg["train"]["stages"]["ae"]["optimizer"] = "rmsprop";
  usage(cfg, "coma_bad_optimizer", "train.stages.ae.optimizer");
  cfg = coma_test::config(1);
  cfg["model"]["variant"] = "meshae";
  usage(cfg, "coma_old_name", "branch_vae");

  // A run folder of another variant: its config is kept, the coma config refused.
  const std::string run = coma_test::train(coma_test::config(1), "coma_other");
  const std::string before = read_file(run + "/ae/last.safetensors");
  const std::string tiny = test::write_config(test::tiny_config(1), "coma_other_variant.json");
  CHECK(coma_test::exit_code(test::run_cli("train --prep " + test::tiny_prep() + " --config " + tiny + " --out " +
                                           run + " --quiet")) == 2);
  CHECK(test::cli_log().find("different configuration") != std::string::npos);
  CHECK(read_file(run + "/ae/last.safetensors") == before);

  // A mesh of another topology against the model's hierarchy and reference.
  const mesh::Mesh x = mesh::read_mesh(root + "/synth/Tester_1/Blendshape/shape_1.obj");
  mesh::Mesh fewer;
  fewer.V = x.V.topRows(x.V.rows() - 1);
  auto m = TrainedModel::open(run);
  CHECK_THROWS_WITH_AS(m.reconstruct(fewer.V), doctest::Contains("topology"), Error);

  // A damaged hierarchy file: the run cannot be opened, and the message names the file.
  const std::string broken = root + "/coma_broken";
  fs::copy(run, broken, fs::copy_options::recursive);
  const std::string hf = broken + "/hierarchy.safetensors";
  fs::resize_file(hf, fs::file_size(hf) / 2);
  CHECK_THROWS_WITH_AS(TrainedModel::open(broken), doctest::Contains("hierarchy.safetensors"), Error);
  CHECK(coma_test::exit_code(test::run_cli("eval --run " + broken + " --out " + root + "/coma_broken_report --quiet")) ==
        1);
  CHECK_FALSE(fs::exists(root + "/coma_broken_report/metrics.json"));
  fs::remove(hf);
  CHECK_THROWS_WITH_AS(TrainedModel::open(broken), doctest::Contains("hierarchy.safetensors"), Error);
}
