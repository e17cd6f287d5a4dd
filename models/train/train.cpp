#include "models/train/train.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "layers/dist/comm.hpp"
#include "models/train/run_lock.hpp"
#include "models/train/trainer.hpp"

namespace mg::model {

std::vector<int> validation_identities(const std::vector<int>& train_ids, double fraction) {
  const int n = int(train_ids.size());
  if (n < 2)
    throw UsageError(msg("training needs at least 2 training identities (1 for validation), the data has ", n));
  int k = int(std::ceil(fraction * n));
  k = std::max(1, std::min(k, n - 1));
  return std::vector<int>(train_ids.end() - k, train_ids.end());
}

ValidationSplit validation_split(const data::PreparedData& prep, double fraction) {
  ValidationSplit v;
  if (prep.test_expressions().empty()) {
    v.identities = validation_identities(prep.train_identities(), fraction);
    return v;
  }
  std::vector<int> train;
  for (int e = 0; e < prep.expressions(); ++e)
    if (!std::binary_search(prep.test_expressions().begin(), prep.test_expressions().end(), e)) train.push_back(e);
  const int n = int(train.size());
  if (n < 2)
    throw UsageError(msg(prep.dir(), ": an expression split needs at least 2 training expressions (1 for validation), it has ", n));
  const int k = std::max(1, std::min(int(std::ceil(fraction * n)), n - 1));
  v.expressions.assign(train.end() - k, train.end());
  return v;
}

std::vector<StageSummary> train(const TrainOptions& opt) {
  if (opt.prep.empty() || opt.config_path.empty() || opt.out.empty())
    throw UsageError("train: --prep, --config and --out are required");
  Config cfg = load_config(opt.config_path);
  if (opt.has_seed) cfg.train.seed = opt.seed;
  const auto names = stage_names(cfg.model);
  std::vector<size_t> selected;  // indices into names, in training order
  for (size_t i = 0; i < names.size(); ++i)
    if (opt.stage == "all" || opt.stage == names[i]) selected.push_back(i);
  if (selected.empty()) {
    std::string known;
    for (auto& n : names) known += " " + n;
    throw UsageError(
        msg("train: --stage '", printable(opt.stage), "' is not a stage of this model (stages:", known, ", all)"));
  }
  nn::dist::Comm::init();
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  data::PreparedData prep = data::PreparedData::open(opt.prep);
  check_training_memory(cfg, prep.vertices(), opt.config_path);
  // Before the first write into RUN; refuses a second writer at once. Rank 0 alone writes RUN.
  std::unique_ptr<RunLock> lock;
  if (nn::dist::Comm::world().rank() == 0) lock = std::make_unique<RunLock>(opt.out);
  Trainer t(prep, cfg, opt.out, opt.quiet, {opt.shard_optimizer, opt.check_replicas});
  std::vector<StageSummary> out;
  for (size_t index : selected) out.push_back(t.run(names[index], index, opt.resume));
  return out;
}

}  // namespace mg::model
