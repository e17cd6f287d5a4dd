// The run folder's shared definitions: the stage list, the file names and the log reader that
// train --resume, eval's metrics and the report's curves all use.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "models/net/model_config.hpp"
#include "models/train/run_files.hpp"
#include "models/train/run_log.hpp"
#include "tests/message_text.hpp"
#include "train_fixture.hpp"

using namespace mg;
using namespace mg::model;

TEST_CASE("stages: one list of names, in training order per variant, an unknown name refused with the list") {
  for (const StageName& s : kStages) CHECK(stage_from_name(s.name) == s.stage);
  ModelConfig m;
  CHECK(stage_names(m) == std::vector<std::string>{"id", "exp", "fusion", "e2e"});
  m.fusion = false;
  CHECK(stage_names(m) == std::vector<std::string>{"id", "exp", "e2e"});
  m.variant = Variant::BranchVae;
  CHECK(stage_names(m) == std::vector<std::string>{"ae"});
  try {
    stage_from_name("fusoin\x07");
    FAIL("an unknown stage was accepted");
  } catch (const UsageError& e) {
    const std::string w = e.what();
    CHECK_MESSAGE(w.find("unknown stage 'fusoin\\x07' (expected one of id, exp, fusion, e2e, ae)") == 0, w);
  }
}

TEST_CASE("run log: records in file order, a bad line refused with the file and its line number") {
  const std::string dir = test::models_tmp() + "/run-log-reader", path = dir + "/id/" + run_files::kLog;
  std::filesystem::create_directories(dir + "/id");
  CHECK(read_log(path).empty());  // no log yet: no records
  std::ofstream(path) << "{\"epoch\": 0, \"train\": {\"L_total\": 2.5}, \"val\": {\"objective\": 1.5}}\n\n"
                      << "{\"epoch\": 1, \"train\": {\"L_total\": null}, \"val\": {}}\n";
  const auto records = read_log(path);
  REQUIRE(records.size() == 2);
  CHECK(records[1].epoch == 1);
  CHECK(records[0].text.find("\"epoch\": 0") != std::string::npos);

  std::ofstream(dir + "/" + run_files::kConfig) << test::tiny_config(1).dump();
  const auto curves = training_curves(dir);
  REQUIRE(curves.size() == 1);  // only the id stage has a log
  CHECK(curves[0].stage == "id");
  CHECK(curves[0].train_L_total == std::vector<double>{2.5, 0.0});
  CHECK(curves[0].val_objective == std::vector<double>{1.5, 0.0});

  const std::string bad[] = {"{\"epoch\": 0}\n{\"epoch\": -1}\n", "{\"epoch\": 0}\n{\"epoch\": 1, \"val\": [1]}\n",
                             std::string("{\"epoch\": 0}\n") + "\x1b[2J" + "\xff garbage\n"};
  for (const std::string& text : bad) {
    std::ofstream(path, std::ios::binary) << text;
    try {
      read_log(path);
      FAIL("a bad log line was accepted");
    } catch (const Error& e) {
      const std::string w = e.what();
      CHECK_MESSAGE(w.find(path + ": line 2 is not a log record") == 0, w);
      CHECK_MESSAGE(test::is_message_text(w), w);
    }
  }
}
