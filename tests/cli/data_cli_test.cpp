// meshgrad synth / prepare through the binary: exit codes 0 (ok), 1 (runtime error), 2 (usage).
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;

int exit_code_of(const std::string& args) {
  std::string cmd = std::string(MESHGRAD_CLI) + " " + args + " >/dev/null 2>&1";
  int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string scratch(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("meshgrad-data-cli-" + std::to_string(::getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p.string();
}

// Runs `meshgrad synth ARGS` and keeps what it wrote on stderr.
int run_synth(const std::string& args, std::string& err) {
  const std::string err_file = scratch("synth-err.txt");
  std::string cmd = std::string(MESHGRAD_CLI) + " synth " + args + " >/dev/null 2>" + err_file;
  int status = std::system(cmd.c_str());
  std::ifstream in(err_file);
  err.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("data CLI: synth and prepare exit 0 on success and write their outputs") {
  auto d = scratch("synth"), prep = scratch("prep");
  const std::string model = std::string(" --model ") + MESHGRAD_SOURCE_DIR + "/data/ict-face";
  CHECK(exit_code_of("synth --help") == 0);
  CHECK(exit_code_of("prepare --help") == 0);
  REQUIRE(exit_code_of("synth --out " + d + " --identities 4 --expressions 3 --vertices 600 --seed 3 --quiet" +
                       model) == 0);
  CHECK(fs::exists(d + "/Tester_4/Blendshape/shape_2.obj"));
  CHECK(fs::exists(d + "/meta.json"));
  REQUIRE(exit_code_of("prepare --data " + d + " --layout fwh --out " + prep + " --augment 2 --threads 2 --quiet") ==
          0);
  CHECK(fs::exists(prep + "/manifest.json"));
  CHECK(fs::exists(prep + "/dr.npy"));
  // The manifest records the augmentation's sign rule and m.
  auto manifest = [](const std::string& p) {
    std::ifstream in(p + "/manifest.json");
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  CHECK(manifest(prep).find("\"signs\": \"positive\"") != std::string::npos);
  auto signed_prep = scratch("prep-signed");
  REQUIRE(exit_code_of("prepare --data " + d + " --layout fwh --out " + signed_prep +
                       " --augment 2 --augment-m 2 --augment-signs random --quiet") == 0);
  CHECK(manifest(signed_prep).find("\"signs\": \"random\"") != std::string::npos);
  CHECK(manifest(signed_prep).find("\"m\": 2") != std::string::npos);
}

TEST_CASE("data CLI: usage errors exit 2, runtime errors exit 1") {
  auto out = scratch("bad");
  CHECK(exit_code_of("synth") == 2);                                   // --out missing
  CHECK(exit_code_of("synth --out " + out + " --identities 0") == 2);  // impossible count
  CHECK(exit_code_of("synth --out " + out + " --bogus 1") == 2);       // unknown option
  CHECK(exit_code_of("synth --out " + out + " --seed x") == 2);        // not an integer
  CHECK(exit_code_of("prepare --data " + out + " --layout xyz --out " + out + "p") == 2);
  CHECK(exit_code_of("prepare --layout fwh --out " + out + "p") == 2);  // --data missing
  CHECK(exit_code_of("prepare --data " + out + " --layout fwh --out " + out + "p --augment-signs up") == 2);
  CHECK(exit_code_of("prepare --data " + out + " --layout fwh --out " + out + "p --augment-m 0") == 2);
  CHECK(exit_code_of("prepare --data " + out + "/none --layout fwh --out " + out + "p") == 1);  // no such folder
  CHECK(exit_code_of("synth --out " + out + " --model " + out + "/no-model") == 1);
  CHECK(!fs::exists(out + "p"));
  CHECK(!fs::exists(out));
}

TEST_CASE("data CLI: synth variation out-of-range values are usage errors naming the flag and the range") {
  auto out = scratch("variation-bad");
  const std::string model = std::string(" --model ") + MESHGRAD_SOURCE_DIR + "/data/ict-face" +
                            " --identities 1 --expressions 1 --vertices 300 --out " + out;
  struct Bad {
    std::string args, flag, range;
  };
  for (const Bad& c :
       {Bad{"--identity-modes 0", "--identity-modes", "1..100"},
        Bad{"--identity-modes 101", "--identity-modes", "1..100"},
        Bad{"--intensity-jitter -0.1", "--intensity-jitter", "[0, 1)"},
        Bad{"--intensity-jitter 1", "--intensity-jitter", "[0, 1)"}, Bad{"--jaw-hinge -5", "--jaw-hinge", "[0, 60]"},
        Bad{"--jaw-hinge 61", "--jaw-hinge", "[0, 60]"}, Bad{"--jaw-hinge nan", "--jaw-hinge", ""}}) {
    std::string err;
    CHECK_MESSAGE(run_synth(c.args + model, err) == 2, c.args);
    CHECK_MESSAGE(err.find(c.flag) != std::string::npos, c.args, ": ", err);
    CHECK_MESSAGE(err.find(c.range) != std::string::npos, c.args, ": ", err);
  }
  CHECK(!fs::exists(out));
  std::string err;
  CHECK(run_synth("--help", err) == 0);
}
