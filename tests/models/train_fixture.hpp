#pragma once
// A tiny prepared dataset for the training tests, made once per test binary with the real
// commands: meshgrad synth (14 identities x 5 expressions, ~300 vertices) + meshgrad prepare
// (2 test identities, 8 augmented), and a small-channel config writer.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

namespace mg::test {

inline std::string models_tmp() {
  static const std::string dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("meshgrad-models-test-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d.string();
  }();
  return dir;
}

inline int run_cli(const std::string& args) {
  const std::string cmd = std::string(MESHGRAD_CLI) + " " + args + " > " + models_tmp() + "/cli.log 2>&1";
  return std::system(cmd.c_str());
}

inline std::string cli_log() {
  std::ifstream in(models_tmp() + "/cli.log");
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// PREP of the fixture dataset (built on first use).
inline const std::string& tiny_prep() {
  static const std::string prep = [] {
    const std::string root = models_tmp();
    REQUIRE(run_cli("synth --out " + root + "/synth --identities 14 --expressions 5 --vertices 300 --seed 3 --quiet") ==
            0);
    REQUIRE(run_cli("prepare --data " + root + "/synth --layout fwh --out " + root +
                    "/prep --test-identities 2 --augment 8 --quiet") == 0);
    return root + "/prep";
  }();
  return prep;
}

// A small network (the paper's topology with narrow layers), epochs per stage as given.
inline nlohmann::json tiny_config(int epochs, const std::string& features = "dr", bool fusion = true) {
  nlohmann::json stage = {{"epochs", epochs}, {"lr", 2e-3}, {"gamma", 0.8}, {"every", 4}, {"batch", 4}};
  nlohmann::json stages = {{"id", stage}, {"exp", stage}, {"e2e", stage}};
  if (fusion) stages["fusion"] = stage;
  return {{"model",
           {{"features", features},
            {"fusion", fusion},
            {"latent_id", 8},
            {"latent_exp", 4},
            {"enc_channels", {16, 16}},
            {"hidden", 32},
            {"fusion_pre", {16, 16}},
            {"fusion_residual", 1},
            {"fusion_post", {16}}}},
          {"train", {{"seed", 5}, {"validation_fraction", 0.1}, {"stages", stages}}}};
}

inline std::string write_config(const nlohmann::json& j, const std::string& name) {
  const std::string path = models_tmp() + "/" + name;
  std::ofstream(path) << j.dump(2);
  return path;
}

}  // namespace mg::test
