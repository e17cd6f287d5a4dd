#pragma once
// Tiny trained runs for the eval tests (models and cli): the train fixture's dataset, 2 epochs per
// stage, one disentangled run and one branch_vae run, trained with the real `meshgrad train`.
#include <string>

#include "tests/models/train_fixture.hpp"

namespace mg::test {

inline nlohmann::json tiny_branch_vae_config(int epochs) {
  nlohmann::json stage = {{"epochs", epochs}, {"lr", 2e-3}, {"gamma", 0.8}, {"every", 4}, {"batch", 4}};
  return {{"model",
           {{"variant", "branch_vae"},
            {"fusion", false},
            {"latent_ae", 8},
            {"enc_channels", {16, 16}},
            {"hidden", 32},
            {"fusion_pre", {16, 16}},
            {"fusion_residual", 1},
            {"fusion_post", {16}}}},
          {"train", {{"seed", 5}, {"validation_fraction", 0.1}, {"stages", {{"ae", stage}}}}}};
}

inline std::string train_tiny(const nlohmann::json& cfg, const std::string& name) {
  const std::string out = models_tmp() + "/" + name;
  const std::string c = write_config(cfg, name + ".json");
  REQUIRE_MESSAGE(run_cli("train --prep " + tiny_prep() + " --config " + c + " --out " + out + " --quiet") == 0,
                  cli_log());
  return out;
}

inline const std::string& tiny_run() {
  static const std::string run = train_tiny(tiny_config(2), "eval-run");
  return run;
}

inline const std::string& tiny_branch_vae_run() {
  static const std::string run = train_tiny(tiny_branch_vae_config(2), "eval-branch-vae");
  return run;
}

}  // namespace mg::test
