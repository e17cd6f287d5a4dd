// Reliability through the binary: option and config integers that do not fit are refused by name,
// sizes that would not fit in memory are refused before allocation, synth --vertices meets its
// target, RUN/final.safetensors is replaced atomically (a new inode, never rewritten in place), and
// a NaN in the training data stops the stage by name (or is skipped and counted).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "autograd/base/npy.hpp"
#include "fault_fixture.hpp"

using namespace mg::test::fault;

namespace {

const std::string kModel = std::string(" --model ") + MESHGRAD_SOURCE_DIR + "/data/ict-face";

std::string write_config(const std::string& name, const nlohmann::json& j) {
  const std::string path = root() + "/" + name;
  std::ofstream(path) << j.dump(2);
  return path;
}

}  // namespace

TEST_CASE("reliability CLI: synth --vertices 300 writes 300 vertices (within 5 %), not the 452 of locked boundaries") {
  std::ifstream in(synth_data() + "/meta.json");
  REQUIRE(in);
  const auto meta = nlohmann::json::parse(in);
  const int v = meta.at("counts").at("vertices").get<int>();
  MESSAGE("synth --vertices 300: " << v << " vertices");
  CHECK(v >= 300);
  CHECK(v <= 315);
}

TEST_CASE("reliability CLI: integer options beyond int are refused, not wrapped") {
  const std::string out = root() + "/never";
  Run r = cli_shell("synth --out " + out + " --identities 4294967297" + kModel);  // would wrap to 1
  CHECK(r.code == 2);
  CHECK(r.err.find("--identities expects an integer in [-2147483648, 2147483647], got 4294967297") !=
        std::string::npos);
  r = cli_shell("prepare --data " + out + " --layout fwh --out " + out + "p --augment 99999999999999999999");
  CHECK(r.code == 2);
  CHECK(r.err.find("--augment expects an integer") != std::string::npos);
  CHECK(!fs::exists(out));
  CHECK(!fs::exists(out + "p"));
}

TEST_CASE(
    "reliability CLI: prepare --augment with more than memory holds is refused with the size, before allocating") {
  const std::string out = root() + "/prep-huge";
  Run r = cli_shell("prepare --data " + synth_data() + " --layout fwh --out " + out +
                    " --test-identities 1 --augment 2000000000 --quiet");
  CHECK(r.code == 2);
  CHECK_MESSAGE(r.err.find("prepare: --augment 2000000000 needs ") != std::string::npos, r.err);
  CHECK(r.err.find("more than this machine's") != std::string::npos);
  CHECK(!fs::exists(out));
}

TEST_CASE("reliability CLI: a config too large for memory is refused with its estimate, before the model is built") {
  const nlohmann::json huge = {
      {"model",
       {{"enc_channels", {4096, 4096}}, {"hidden", 4096}, {"fusion_pre", {4096, 4096}}, {"fusion_residual", 64}}},
      {"train", {{"batch", 65536}}}};
  const std::string run = root() + "/run-huge";
  Run r = cli_shell("train --prep " + tiny_prep() + " --config " + write_config("huge.json", huge) + " --out " + run +
                    " --quiet");
  CHECK(r.code == 2);
  CHECK_MESSAGE(r.err.find("huge.json: this model needs about ") != std::string::npos, r.err);
  CHECK(r.err.find(" vertices (") != std::string::npos);
  CHECK(r.err.find("more than this machine's") != std::string::npos);
  CHECK(!fs::exists(run + "/config.json"));
}

TEST_CASE("reliability CLI: final.safetensors is replaced atomically (new inode), equal to the last stage's best") {
  nlohmann::json stage = {{"epochs", 1}, {"lr", 2e-3}, {"batch", 4}};
  const nlohmann::json cfg = {
      {"model", {{"variant", "branch_vae"}, {"latent_ae", 4}, {"enc_channels", {8}}, {"hidden", 8}}},
      {"train", {{"seed", 3}, {"stages", {{"ae", stage}}}}}};
  const std::string run = root() + "/run-final", config = write_config("final.json", cfg);
  Run r = cli_shell("train --prep " + tiny_prep() + " --config " + config + " --out " + run + " --quiet --threads 1");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const std::string final_path = run + "/final.safetensors", link = run + "/final-before.safetensors";
  REQUIRE(fs::exists(final_path));
  fs::create_hard_link(final_path, link);
  struct stat before {
  }, after{};
  REQUIRE(::stat(final_path.c_str(), &before) == 0);
  // The stage is complete: --resume trains nothing and writes final again.
  r = cli_shell("train --prep " + tiny_prep() + " --config " + config + " --out " + run +
                " --resume --quiet --threads 1");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  REQUIRE(::stat(final_path.c_str(), &after) == 0);
  // An in-place copy (the old fs::copy_file) keeps the inode: a kill mid-copy leaves a torn final.
  CHECK(after.st_ino != before.st_ino);
  CHECK(file_bytes(final_path) == file_bytes(run + "/ae/best.safetensors"));
  CHECK(file_bytes(link) == file_bytes(final_path));  // the old file was left whole
}

namespace {

std::string copy_prep(const std::string& name) {
  const std::string out = root() + "/" + name;
  fs::remove_all(out);
  fs::copy(tiny_prep(), out, fs::copy_options::recursive);
  return out;
}

// Puts a NaN at value 4 of each mesh in `meshes` (all meshes when empty) of DATA's DR features
// (dr.npy, M x V x 9).
void poison(const std::string& data, const std::vector<int>& meshes) {
  auto dr = mg::read_npy<float>(data + "/dr.npy");
  const int64_t M = dr.shape.at(0), row = dr.size() / M;
  for (int64_t k = 0; k < M; ++k)
    if (meshes.empty() || std::find(meshes.begin(), meshes.end(), int(k)) != meshes.end())
      dr.data[size_t(k * row + 4)] = std::numeric_limits<float>::quiet_NaN();
  mg::write_npy(data + "/dr.npy", dr);
}

nlohmann::json nan_config(int epochs, int batch, const char* on_nonfinite) {
  return {
      {"model", {{"variant", "branch_vae"}, {"features", "dr"}, {"latent_ae", 4}, {"enc_channels", {8}}, {"hidden", 8}}},
      {"train",
       {{"seed", 3},
        {"on_nonfinite", on_nonfinite},
        {"stages", {{"ae", {{"epochs", epochs}, {"lr", 2e-3}, {"batch", batch}}}}}}}};
}

}  // namespace

TEST_CASE(
    "reliability CLI: a NaN in the data stops the stage naming step, loss term and tensor and keeps the last checkpoint") {
  // One clean epoch, then the same PREP path with NaN features, resumed for two more epochs.
  const std::string data = copy_prep("prep-nan-stop"), run = root() + "/run-nan-stop";
  Run r = cli_shell("train --prep " + data + " --config " + write_config("nan1.json", nan_config(1, 4, "stop")) +
                    " --out " + run + " --quiet --threads 1");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const std::string last = run + "/ae/last.safetensors", before = file_bytes(last);
  REQUIRE(!before.empty());
  poison(data, {});
  r = cli_shell("train --prep " + data + " --config " + write_config("nan3.json", nan_config(3, 4, "stop")) +
                " --out " + run + " --resume --quiet --threads 1");
  CHECK(r.code == 1);
  CHECK_MESSAGE(r.err.find("stage ae: non-finite L_") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find(" from input tensor G (prepared mesh ") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find(", value 4) at epoch 1 step 0 (global step ") != std::string::npos, r.err);
  CHECK_MESSAGE(r.err.find("the last good checkpoint " + last + " is kept") != std::string::npos, r.err);
  CHECK(file_bytes(last) == before);  // neither rewritten nor torn
}

TEST_CASE("reliability CLI: on_nonfinite skip skips and counts each bad batch and finishes the stage") {
  // The stop message names a training mesh; poison only that one (validation stays finite).
  const std::string all = copy_prep("prep-nan-find"), run0 = root() + "/run-nan-find";
  poison(all, {});
  Run r = cli_shell("train --prep " + all + " --config " + write_config("nanf.json", nan_config(1, 1, "stop")) +
                    " --out " + run0 + " --quiet --threads 1");
  REQUIRE(r.code == 1);
  const std::string key = "prepared mesh ";
  const size_t at = r.err.find(key);
  REQUIRE_MESSAGE(at != std::string::npos, r.err);
  const int mesh = std::stoi(r.err.substr(at + key.size()));
  const std::string one = copy_prep("prep-nan-skip"), run = root() + "/run-nan-skip";
  poison(one, {mesh});
  r = cli_shell("train --prep " + one + " --config " + write_config("nans.json", nan_config(2, 1, "skip")) + " --out " +
                run + " --quiet --threads 1");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  std::ifstream log(run + "/ae/log.jsonl");
  std::vector<nlohmann::json> lines;
  for (std::string l; std::getline(log, l);) lines.push_back(nlohmann::json::parse(l));
  REQUIRE(lines.size() == 2);
  // Batch 1: the poisoned mesh's own batch (and, if it is a neutral, those using it as G_id) is
  // skipped in every epoch, the others are applied; both counts are cumulative over the stage.
  const int skipped = lines[0]["skipped"].get<int>(), steps = lines[0]["steps"].get<int>();
  CHECK(skipped >= 1);
  CHECK(steps >= 1);
  CHECK(lines[1]["skipped"].get<int>() == 2 * skipped);
  CHECK(lines[1]["steps"].get<int>() == 2 * steps);
  CHECK(std::isfinite(lines[1]["val"]["objective"].get<double>()));
  CHECK(fs::exists(run + "/final.safetensors"));
}
