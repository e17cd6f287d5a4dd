// The one reader of JSON files (autograd/base/json_file.hpp) and the strict field reader: what a
// refusal says (the file, the position, what was expected, text only) and which error it is.
#include <doctest/doctest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "autograd/base/json_fields.hpp"
#include "autograd/base/json_file.hpp"
#include "tests/message_text.hpp"

namespace {

std::string write(const std::string& name, const std::string& bytes) {
  const std::string path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

template <typename Fn>
std::string refusal(Fn fn) {
  try {
    fn();
  } catch (const mg::Error& e) { return e.what(); }
  return "";
}

}  // namespace

TEST_CASE("read_json_file: a bad file is refused with its name, the position and what was expected") {
  const std::string ok = write("mg-json-ok.json", "{\"a\": [1, 2]}");
  CHECK(mg::read_json_file(ok, "a test object")["a"][1] == 2);

  const std::string bad = write("mg-json-bad.json", std::string("{\"a\": 1,\n ") + "\x1b[2J" + "\xff }");
  const std::string m = refusal([&] { mg::read_json_file(bad, "a test object"); });
  CHECK_MESSAGE(m.find(bad + ": not valid JSON (") == 0, m);
  CHECK_MESSAGE(m.find("line 2, column 2") != std::string::npos, m);
  CHECK_MESSAGE(m.find("; expected a test object") != std::string::npos, m);
  CHECK_MESSAGE(mg::test::is_message_text(m), m);

  const std::string missing = bad + ".none";
  const std::string gone = refusal([&] { mg::read_json_file(missing, "a test object"); });
  CHECK_MESSAGE(gone.find(missing + ": cannot open (No such file or directory); expected a test object") == 0, gone);
  const std::string dir = std::filesystem::temp_directory_path().string();
  CHECK(refusal([&] { mg::read_json_file(dir, "x"); }).find(dir + ": cannot open (is a directory)") == 0);
}

TEST_CASE("read_json_file and JsonFields: a usage file throws UsageError, a data file Error") {
  const std::string bad = write("mg-json-blame.json", "[1,");
  CHECK_THROWS_AS(mg::read_json_file(bad, "a config", mg::Blame::Usage), mg::UsageError);
  bool usage = false;
  try {
    mg::read_json_file(bad, "a manifest");
  } catch (const mg::UsageError&) { usage = true; } catch (const mg::Error&) {
  }
  CHECK(!usage);

  const nlohmann::json j = {{"shape", {2, -3}}, {"n", "x"}};
  mg::JsonFields data(j, "m.json", "arrays", mg::Blame::Data);
  CHECK(data.get<std::vector<int64_t>>("shape", {}) == std::vector<int64_t>{2, -3});
  const std::string m = refusal([&] { data.required<int>("n"); });
  CHECK(m == "m.json: arrays.n: expected an integer, got \"x\"");
  usage = false;
  try {
    data.required<int>("missing");
  } catch (const mg::UsageError&) { usage = true; } catch (const mg::Error& e) {
    CHECK(std::string(e.what()) == "m.json: arrays.missing: missing required key");
  }
  CHECK(!usage);
  mg::JsonFields config(j, "c.json");
  CHECK_THROWS_AS(config.required<int>("n"), mg::UsageError);
}
