// The bad-input corpus tests/data/bad/ (written by make_bad.py): every file goes through the reader
// its name selects and must be refused with mg::Error whose message names the file and contains the
// substring tests/data/bad/expected.json gives for it; mesh files and configs also go through the
// CLI (exit 1 for bad data, 2 for a bad config). Never a crash, never another exception type.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "fault_fixture.hpp"
#include "layers/safetensors.hpp"
#include "mesh/io.hpp"
#include "models/data/dataset_fwh.hpp"
#include "models/net/model_config.hpp"
#include "tests/message_text.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kBad = std::string(MESHGRAD_SOURCE_DIR) + "/tests/data/bad";

nlohmann::json manifest() {
  std::ifstream in(kBad + "/expected.json");
  REQUIRE(in);
  return nlohmann::json::parse(in);
}

std::string ext_of(const std::string& name) {
  auto d = name.rfind('.');
  return d == std::string::npos ? "" : name.substr(d + 1);
}

// Runs the reader for NAME; returns the mg::Error message, or "" when the input was accepted.
std::string read_with_its_reader(const std::string& name) {
  const std::string path = kBad + "/" + name, ext = ext_of(name);
  try {
    if (ext == "obj" || ext == "ply" || ext == "off") {
      mg::mesh::read_mesh(path);
    } else if (ext == "npy") {
      mg::read_npy<float>(path);
    } else if (ext == "safetensors") {
      mg::nn::SafetensorsReader r(path);
      for (auto& [t, e] : r.entries()) {
        std::vector<unsigned char> buf(e.end - e.begin);
        r.read(t, e.dtype, e.shape, buf.data());
      }
    } else if (ext == "json") {
      mg::model::load_config(path);
    } else if (name.rfind("fwh_", 0) == 0) {
      mg::data::DatasetOptions o;
      o.threads = 1;
      mg::data::read_fwh(path, o);
    } else {
      FAIL("no reader for " << name);
    }
  } catch (const mg::Error& e) { return e.what(); }
  return "";
}

}  // namespace

TEST_CASE("bad input: the manifest covers every file of tests/data/bad and nothing else") {
  auto m = manifest();
  std::vector<std::string> present;
  for (auto& e : fs::directory_iterator(kBad)) {
    std::string n = e.path().filename().string();
    if (n == "expected.json" || n == "make_bad.py") continue;
    present.push_back(n);
    CHECK_MESSAGE(m.contains(n), n << " has no entry in expected.json");
  }
  for (auto& [n, v] : m.items()) {
    CHECK_MESSAGE(fs::exists(kBad + "/" + n), "expected.json names " << n << ", which does not exist");
    CHECK_MESSAGE(v.is_string(), n << ": the expected message must be a string");
  }
  CHECK(present.size() >= 30);
}

TEST_CASE("bad input: each reader refuses its file with a message naming the file and the problem") {
  const auto m = manifest();  // keep it alive: items() of a temporary dangles inside the loop
  for (auto& [name, want] : m.items()) {
    CAPTURE(name);
    const std::string got = read_with_its_reader(name);
    REQUIRE_MESSAGE(!got.empty(), name << " was accepted");
    CHECK_MESSAGE(got.find(kBad + "/" + name) != std::string::npos, "message does not name the file: " << got);
    CHECK_MESSAGE(got.find(want.get<std::string>()) != std::string::npos,
                  "expected '" << want.get<std::string>() << "' in: " << got);
    CHECK_MESSAGE(mg::test::is_message_text(got), "raw bytes in: " << mg::printable(got, got.size()));
  }
}

TEST_CASE("bad input: the CLI exits 1 on a bad mesh and 2 on a bad config, with the reader's message") {
  const auto m = manifest();  // keep it alive: items() of a temporary dangles inside the loop
  for (auto& [name, want] : m.items()) {
    const std::string ext = ext_of(name), path = kBad + "/" + name;
    CAPTURE(name);
    if (ext == "obj" || ext == "ply" || ext == "off") {
      const auto r = mg::test::fault::cli_shell("mesh info '" + path + "'");
      CHECK(r.code == 1);
      CHECK_MESSAGE(r.err.find(want.get<std::string>()) != std::string::npos, r.err);
      CHECK_MESSAGE(mg::test::is_message_text(r.err), "raw bytes in: " << mg::printable(r.err, r.err.size()));
    } else if (ext == "json") {
      // The config is read before the prepared data, so a missing --prep does not mask it.
      const auto r = mg::test::fault::cli_shell("train --prep /nonexistent-prep --out /nonexistent-run --config '" +
                                                path + "' --quiet");
      CHECK(r.code == 2);
      CHECK_MESSAGE(r.err.find(want.get<std::string>()) != std::string::npos, r.err);
      CHECK_MESSAGE(mg::test::is_message_text(r.err), "raw bytes in: " << mg::printable(r.err, r.err.size()));
    }
  }
}
