// A PREP manifest names its arrays' files; one naming a file outside the prepared folder (an
// absolute path, a '..' step) is refused by train with exit 1 and a message naming the manifest and
// the key, even when the file it points at is a valid array of the right shape. Configs and
// checkpoints name no files (a config's keys are checked strictly, a checkpoint holds tensors).
#include <doctest/doctest.h>

#include <fstream>
#include <string>

#include "tests/cli/fault_fixture.hpp"

using namespace mg::test::fault;

TEST_CASE("manifest paths: an array file outside the prepared folder is refused by name") {
  const std::string cfg = smoke_config(1), dr = fs::absolute(tiny_prep() + "/dr.npy").lexically_normal().string();
  const std::string outside[] = {dr, "../prep/dr.npy", "sub/../../prep/dr.npy", "..", "/dev/zero"};
  int refused = 0;
  for (const std::string& file : outside) {
    CAPTURE(file);
    const std::string prep = root() + "/prep-path";
    fs::remove_all(prep);
    fs::copy(tiny_prep(), prep, fs::copy_options::recursive);
    nlohmann::json m = nlohmann::json::parse(file_bytes(prep + "/manifest.json"));
    REQUIRE(m["arrays"]["dr"]["file"] == "dr.npy");
    m["arrays"]["dr"]["file"] = file;
    std::ofstream(prep + "/manifest.json") << m.dump(1);
    const std::string run = root() + "/run-path";
    Run r = cli(train_args(prep, cfg, run, false));
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find(prep +
                             "/manifest.json: arrays.dr.file: expected a file name inside the prepared folder "
                             "(not empty, not absolute, no '..'), got " +
                             nlohmann::json(file).dump()) != std::string::npos,
                  r.err);
    CHECK(!fs::exists(run));
    refused += r.code == 1;
  }
  // The same manifest with a name inside the folder (a sub-folder) is read as before.
  const std::string prep = root() + "/prep-path";
  fs::create_directories(prep + "/arrays");
  fs::rename(prep + "/dr.npy", prep + "/arrays/dr.npy");
  nlohmann::json m = nlohmann::json::parse(file_bytes(prep + "/manifest.json"));
  m["arrays"]["dr"]["file"] = "arrays/dr.npy";
  std::ofstream(prep + "/manifest.json") << m.dump(1);
  Run ok = cli(train_args(prep, cfg, root() + "/run-path-inside", false));
  CHECK_MESSAGE(ok.code == 0, ok.err);
  MESSAGE(refused << " manifests naming a file outside PREP refused");
}
