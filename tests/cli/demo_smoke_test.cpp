// The demo's pipeline end to end on a tiny dataset with the committed smoke config
// (configs/smoke.json): every stage trains, with augmented expressions and weight decay on, and
// eval reports both protocols, intervals, the baselines' ranks and the linearity diagnostic.
#include <doctest/doctest.h>

#include "tests/models/eval_check.hpp"
#include "tests/models/eval_fixture.hpp"

TEST_CASE("cli: configs/smoke.json trains every stage and eval reports both protocols and the linearity diagnostic") {
  const std::string root = mg::test::models_tmp(), run = root + "/smoke-run", out = root + "/smoke-eval";
  REQUIRE_MESSAGE(
      mg::test::run_cli("train --prep " + mg::test::tiny_prep() +
                        " --config " MESHGRAD_SOURCE_DIR "/configs/smoke.json --out " + run + " --quiet") == 0,
      mg::test::cli_log());
  for (const char* stage : {"id", "exp", "fusion", "e2e"})
    CHECK(!mg::test::slurp(run + "/" + stage + "/log.jsonl").empty());
  const auto cfg = nlohmann::json::parse(mg::test::slurp(run + "/config.json"));
  CHECK(cfg["train"]["augmented_expressions"] == true);
  CHECK(cfg["train"]["stages"]["e2e"]["weight_decay"]["fusion"] == 2e-5);
  REQUIRE_MESSAGE(mg::test::run_cli("eval --run " + run + " --baselines bilinear,linear --out " + out +
                                    " --figure-meshes 2 --quiet") == 0,
                  mg::test::cli_log());
  const auto m = nlohmann::json::parse(mg::test::slurp(out + "/metrics.json"));
  for (const char* protocol : {"authors", "centroid"})
    for (auto& method : m["methods"]) {
      const auto& e = method[protocol]["E_avd"];
      CHECK(e["ci95"][0].get<double>() <= e["mean"].get<double>());
      CHECK(e["mean"].get<double>() <= e["ci95"][1].get<double>());
    }
  CHECK(m["methods"][0]["authors"].contains("E_avd_identity"));
  CHECK(m["methods"][1]["label"] == "Bilinear (4 x 3)");  // the smoke config's latent sizes
  CHECK(!m["linearity"].is_null());
  const std::string report = mg::test::slurp(out + "/report.md");
  CHECK(report.find("authors' protocol") != std::string::npos);
  CHECK(report.find("Linearity diagnostic") != std::string::npos);
  CHECK(report.find("Accuracy of the parts") != std::string::npos);
  mg::test::check_table_against_metrics(report, m);
}
