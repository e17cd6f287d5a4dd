// Reliability through the binary: option and config integers that do not fit are refused by name,
// sizes that would not fit in memory are refused before allocation, synth --vertices meets its
// target, and RUN/final.safetensors is replaced atomically (a new inode, never rewritten in place).
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;

const std::string& root() {
  static const std::string r = [] {
    fs::path p = fs::temp_directory_path() / ("meshgrad-reliability-cli-" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p.string();
  }();
  return r;
}

struct Run {
  int code;
  std::string err;
};

Run cli(const std::string& args) {
  const std::string err = root() + "/stderr.txt";
  int status = std::system((std::string(MESHGRAD_CLI) + " " + args + " > /dev/null 2> '" + err + "'").c_str());
  std::ifstream f(err);
  std::stringstream ss;
  ss << f.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

const std::string kModel = std::string(" --model ") + MESHGRAD_SOURCE_DIR + "/data/ict-face";

// 4 identities x 2 expressions at 300 vertices, synthesised and prepared once.
const std::string& prep() {
  static const std::string p = [] {
    const std::string synth = root() + "/synth", out = root() + "/prep";
    Run s = cli("synth --out " + synth + " --identities 4 --expressions 2 --vertices 300 --seed 2 --quiet" + kModel);
    REQUIRE_MESSAGE(s.code == 0, s.err);
    Run r = cli("prepare --data " + synth + " --layout fwh --out " + out + " --test-identities 1 --quiet");
    REQUIRE_MESSAGE(r.code == 0, r.err);
    return out;
  }();
  return p;
}

std::string write_config(const std::string& name, const nlohmann::json& j) {
  const std::string path = root() + "/" + name;
  std::ofstream(path) << j.dump(2);
  return path;
}

}  // namespace

TEST_CASE("reliability CLI: synth --vertices 300 writes 300 vertices (within 5 %), not the 452 of locked boundaries") {
  prep();
  std::ifstream in(root() + "/synth/meta.json");
  REQUIRE(in);
  const auto meta = nlohmann::json::parse(in);
  const int v = meta.at("counts").at("vertices").get<int>();
  MESSAGE("synth --vertices 300: " << v << " vertices");
  CHECK(v >= 300);
  CHECK(v <= 315);
}

TEST_CASE("reliability CLI: integer options beyond int are refused, not wrapped") {
  const std::string out = root() + "/never";
  Run r = cli("synth --out " + out + " --identities 4294967297" + kModel);  // would wrap to 1
  CHECK(r.code == 2);
  CHECK(r.err.find("--identities expects an integer in [-2147483648, 2147483647], got 4294967297") != std::string::npos);
  r = cli("prepare --data " + out + " --layout fwh --out " + out + "p --augment 99999999999999999999");
  CHECK(r.code == 2);
  CHECK(r.err.find("--augment expects an integer") != std::string::npos);
  CHECK(!fs::exists(out));
  CHECK(!fs::exists(out + "p"));
}

TEST_CASE("reliability CLI: prepare --augment with more than memory holds is refused with the size, before allocating") {
  const std::string out = root() + "/prep-huge";
  (void)prep();  // the synth dataset
  Run r = cli("prepare --data " + root() + "/synth --layout fwh --out " + out + " --test-identities 1 --augment 2000000000 --quiet");
  CHECK(r.code == 2);
  CHECK_MESSAGE(r.err.find("prepare: --augment 2000000000 needs ") != std::string::npos, r.err);
  CHECK(r.err.find("more than this machine's") != std::string::npos);
  CHECK(!fs::exists(out));
}

TEST_CASE("reliability CLI: a config too large for memory is refused with its estimate, before the model is built") {
  const nlohmann::json huge = {
      {"model", {{"enc_channels", {4096, 4096}}, {"hidden", 4096}, {"fusion_pre", {4096, 4096}}, {"fusion_residual", 64}}},
      {"train", {{"batch", 65536}}}};
  const std::string run = root() + "/run-huge";
  Run r = cli("train --prep " + prep() + " --config " + write_config("huge.json", huge) + " --out " + run + " --quiet");
  CHECK(r.code == 2);
  CHECK_MESSAGE(r.err.find("huge.json: this model needs about ") != std::string::npos, r.err);
  CHECK(r.err.find(" vertices (") != std::string::npos);
  CHECK(r.err.find("more than this machine's") != std::string::npos);
  CHECK(!fs::exists(run + "/config.json"));
}

TEST_CASE("reliability CLI: final.safetensors is replaced atomically (new inode), equal to the last stage's best") {
  nlohmann::json stage = {{"epochs", 1}, {"lr", 2e-3}, {"batch", 4}};
  const nlohmann::json cfg = {
      {"model", {{"variant", "meshae"}, {"latent_ae", 4}, {"enc_channels", {8}}, {"hidden", 8}}},
      {"train", {{"seed", 3}, {"stages", {{"ae", stage}}}}}};
  const std::string run = root() + "/run-final", config = write_config("final.json", cfg);
  Run r = cli("train --prep " + prep() + " --config " + config + " --out " + run + " --quiet --threads 1");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const std::string final_path = run + "/final.safetensors", link = run + "/final-before.safetensors";
  REQUIRE(fs::exists(final_path));
  fs::create_hard_link(final_path, link);
  struct stat before {}, after {};
  REQUIRE(::stat(final_path.c_str(), &before) == 0);
  // The stage is complete: --resume trains nothing and writes final again.
  r = cli("train --prep " + prep() + " --config " + config + " --out " + run + " --resume --quiet --threads 1");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  REQUIRE(::stat(final_path.c_str(), &after) == 0);
  // An in-place copy (the old fs::copy_file) keeps the inode: a kill mid-copy leaves a torn final.
  CHECK(after.st_ino != before.st_ino);
  auto bytes = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  CHECK(bytes(final_path) == bytes(run + "/ae/best.safetensors"));
  CHECK(bytes(link) == bytes(final_path));  // the old file was left whole
}
