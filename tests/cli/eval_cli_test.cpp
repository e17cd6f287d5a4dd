// meshgrad eval as a command: outputs, table against metrics.json, exit codes.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include "tests/models/eval_check.hpp"
#include "tests/models/eval_fixture.hpp"

TEST_CASE("cli: eval writes metrics.json, report.md and figures, the table matches the metrics") {
  const std::string out = mg::test::models_tmp() + "/eval-cli";
  REQUIRE_MESSAGE(mg::test::run_cli("eval --run " + mg::test::tiny_run() + " --prep " + mg::test::tiny_prep() +
                                    " --baselines bilinear,linear --out " + out + " --figure-meshes 2 --quiet") == 0,
                  mg::test::cli_log());
  CHECK(mg::test::cli_log().find(out + "/report.md") != std::string::npos);  // prints the report's path
  const auto metrics = nlohmann::json::parse(mg::test::slurp(out + "/metrics.json"));
  const auto labels = mg::test::check_table_against_metrics(mg::test::slurp(out + "/report.md"), metrics);
  CHECK(labels.size() == 4);  // Ours, Bilinear, Linear composite, FLAME
  for (auto& [name, file] : metrics["figures"]["files"].items()) {
    const std::string head = mg::test::slurp(out + "/" + file.get<std::string>()).substr(0, 8);
    CHECK_MESSAGE(head == std::string("\x89PNG\r\n\x1a\n", 8), name);
  }
}

TEST_CASE("cli: eval with a bad --run exits 1 naming the path, unknown option exits 2") {
  const std::string bad = mg::test::models_tmp() + "/no-such-run";
  int rc = mg::test::run_cli("eval --run " + bad + " --prep " + bad);
  CHECK(WEXITSTATUS(rc) == 1);
  CHECK(mg::test::cli_log().find(bad) != std::string::npos);
  rc = mg::test::run_cli("eval --run " + bad + " --frobnicate 3");
  CHECK(WEXITSTATUS(rc) == 2);
  CHECK(mg::test::cli_log().find("--frobnicate") != std::string::npos);
  rc = mg::test::run_cli("eval --run " + bad + " --baselines cubic");
  CHECK(WEXITSTATUS(rc) == 2);
  CHECK(mg::test::cli_log().find("cubic") != std::string::npos);
  rc = mg::test::run_cli("eval --prep " + bad);
  CHECK(WEXITSTATUS(rc) == 2);
  for (const std::string opt : {"--fit-loss normals", "--fit-lr 0", "--fit-prior -1", "--identities validation"}) {
    rc = mg::test::run_cli("eval --run " + bad + " " + opt);
    CHECK_MESSAGE(WEXITSTATUS(rc) == 2, opt);
    CHECK_MESSAGE(mg::test::cli_log().find(opt.substr(0, opt.find(' '))) != std::string::npos, opt);
  }
}

TEST_CASE("cli: eval --identities train measures the training identities, with the baselines fitted on them") {
  const std::string out = mg::test::models_tmp() + "/eval-cli-train";
  REQUIRE_MESSAGE(
      mg::test::run_cli("eval --run " + mg::test::tiny_run() + " --prep " + mg::test::tiny_prep() +
                        " --baselines bilinear --identities train --out " + out + " --figure-meshes 1 --quiet") == 0,
      mg::test::cli_log());
  const auto metrics = nlohmann::json::parse(mg::test::slurp(out + "/metrics.json"));
  CHECK(metrics["data"]["evaluated_on"] == "training identities");
  // The evaluated identities are exactly those the baselines were fitted on (training minus validation).
  CHECK(metrics["data"]["test_identities"] == metrics["baselines"]["identities"]);
  CHECK(mg::test::slurp(out + "/report.md").find("Evaluated on the training identities") != std::string::npos);
}

TEST_CASE("cli: eval --fit-codes N --fit-loss both adds a fitted row for each objective") {
  const std::string out = mg::test::models_tmp() + "/eval-cli-fit-both";
  REQUIRE_MESSAGE(mg::test::run_cli("eval --run " + mg::test::tiny_run() + " --prep " + mg::test::tiny_prep() +
                                    " --baselines none --fit-codes 5 --fit-loss both --fit-lr 0.1 --out " + out +
                                    " --figure-meshes 1 --quiet") == 0,
                  mg::test::cli_log());
  const auto metrics = nlohmann::json::parse(mg::test::slurp(out + "/metrics.json"));
  const auto labels = mg::test::check_table_against_metrics(mg::test::slurp(out + "/report.md"), metrics);
  REQUIRE(metrics["methods"].size() == 3);
  CHECK(metrics["methods"][1]["label"].get<std::string>().find("codes fitted to the features, 5 steps") !=
        std::string::npos);
  CHECK(metrics["methods"][2]["label"].get<std::string>().find("codes fitted to the vertices, 5 steps") !=
        std::string::npos);
  // Two objectives, two fits: the rows differ.
  CHECK(metrics["methods"][1]["authors"]["E_avd"]["mean"] != metrics["methods"][2]["authors"]["E_avd"]["mean"]);
  // Each fitted row records its fit; the encoder's row has none.
  CHECK(metrics["methods"][2]["config"]["fit"] ==
        nlohmann::json{{"steps", 5}, {"lr", 0.1}, {"loss", "vertices"}, {"prior", 0.0}});
  CHECK_FALSE(metrics["methods"][0]["config"].contains("fit"));
}

TEST_CASE("cli: eval --fit-prior labels the fitted row and records its fit") {
  const std::string out = mg::test::models_tmp() + "/eval-cli-fit-prior";
  const std::string common =
      "eval --run " + mg::test::tiny_run() + " --prep " + mg::test::tiny_prep() +
      " --baselines none --fit-codes 5 --fit-loss vertices --fit-lr 0.1 --figure-meshes 1 --quiet";
  REQUIRE_MESSAGE(mg::test::run_cli(common + " --fit-prior 0.5 --out " + out) == 0, mg::test::cli_log());
  const auto metrics = nlohmann::json::parse(mg::test::slurp(out + "/metrics.json"));
  mg::test::check_table_against_metrics(mg::test::slurp(out + "/report.md"), metrics);
  REQUIRE(metrics["methods"].size() == 2);
  CHECK(metrics["methods"][1]["label"].get<std::string>().find("codes fitted to the vertices, 5 steps, prior 0.5") !=
        std::string::npos);
  CHECK(metrics["methods"][1]["config"]["fit"]["prior"] == 0.5);
}
