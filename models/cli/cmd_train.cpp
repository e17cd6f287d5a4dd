// meshgrad train: staged training of the disentangling model (models/train/train.hpp).
#include <cstdio>

#include "autograd/base/error.hpp"
#include "layers/dist/comm.hpp"
#include "models/cli/args.hpp"
#include "models/train/run_files.hpp"
#include "models/train/train.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_train {
namespace {

const char* kUsage =
    "usage: meshgrad train --prep PREP --config CONFIG.json --out RUN [--stage id|exp|fusion|e2e|ae|all]\n"
    "                      [--resume] [--threads T] [--seed S] [--shard-optimizer] [--check-replicas] [--quiet]\n"
    "       mpirun -np N meshgrad train ...   (data-parallel over N ranks, docs/scale-out.md)\n"
    "Trains the stages of the paper (§3.2-3.4: id, exp, fusion, e2e; the branch_vae and coma variants: ae) on a prepared dataset.\n"
    "Each stage writes RUN/<stage>/{last,best}.safetensors and log.jsonl and starts from the previous\n"
    "stage's best; RUN/final.safetensors is the last stage's best (docs/model.md).\n"
    "  --stage S    one stage, or all (default)\n"
    "  --resume     continue interrupted stages from their last checkpoint (bit-identical result)\n"
    "  --seed S     overrides train.seed of the config\n"
    "  --threads T  OpenMP threads (0: default; per rank under mpirun)\n"
    "  --shard-optimizer  under mpirun: each rank keeps Adam's state for 1/N of the parameters (ZeRO-1)\n"
    "  --check-replicas   under mpirun: compare every rank's parameters with rank 0's after every step\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  mg::model::TrainOptions o;
  o.prep = a.required("--prep");
  o.config_path = a.required("--config");
  o.out = a.required("--out");
  o.stage = a.get("--stage", "all");
  o.resume = a.flag("--resume");
  o.threads = a.get_int32("--threads", 0, 0);
  o.has_seed = a.has("--seed");
  o.seed = a.get_seed("--seed", 0);
  o.quiet = a.flag("--quiet");
  o.shard_optimizer = a.flag("--shard-optimizer");
  o.check_replicas = a.flag("--check-replicas");
  a.finish();
  auto stages = mg::model::train(o);
  if (mg::nn::dist::Comm::world().rank() != 0) return 0;  // rank 0 reports for the job
  if (!o.quiet)
    for (auto& s : stages) {
      std::printf("stage %-6s epochs %d  best val %.6g (epoch %d)  %.3f s/step", s.stage.c_str(), s.epochs, s.best_val,
                  s.best_epoch, s.seconds_per_step);
      for (auto& [k, v] : s.last_val)
        if (k.find("_units") != std::string::npos) std::printf("  %s %.4g", k.c_str(), v);
      std::printf("\n");
    }
  if (!o.quiet)
    std::printf("run: %s (model %s)\n", o.out.c_str(),
                mg::model::run_files::in_run(o.out, mg::model::run_files::kFinal).c_str());
  return 0;
}

mg::cli::Command reg{"train", "train the disentangling model stage by stage (id, exp, fusion, e2e)", run};

}  // namespace
}  // namespace cmd_train
