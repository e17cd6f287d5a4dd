#pragma once
// Staged training (paper §3.3, docs/model.md "Stages") of a DrNet<float> on a prepared dataset,
// into a run folder (its files: run_files.hpp).
// Stages: id (L_id + α L_id_kld on the training triplets and the augmented identities), exp
// (L_exp + α L_exp_kld), fusion (L_rec on the frozen branches' outputs decoded from μ), e2e
// (L_total, eq. 6); branch_vae and coma: ae. Each stage starts from the previous stage's best.
// Validation ("best"): the last ceil(validation_fraction · N_train) training identities (at least
// 1, leaving at least 1) are held out of the gradient steps; the test identities are never used.
// On an expression split, training expressions instead (validation_split below).
// Randomness: epoch e of stage s draws its shuffle and its VAE noise from Rng(seed).split(s).split(e)
// only, so a resumed stage repeats exactly what an uninterrupted one would have done.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "models/data/loader.hpp"
#include "models/net/model_config.hpp"

namespace mg::model {

struct TrainOptions {
  std::string prep, config_path, out;
  std::string stage = "all";  // one stage name or "all"
  bool resume = false, quiet = false;
  int threads = 0;        // 0: OpenMP default
  bool has_seed = false;  // --seed overrides train.seed
  uint64_t seed = 0;
  bool shard_optimizer = false;  // under mpirun: each rank keeps Adam's m and v for its shard only
  bool check_replicas = false;   // under mpirun: compare every rank's parameters after every step
};

struct StageSummary {
  std::string stage;
  int epochs = 0, best_epoch = -1;
  int64_t steps = 0, skipped_batches = 0;
  double best_val = 0, seconds = 0, seconds_per_step = 0;
  std::map<std::string, double> last_train, last_val;  // the final epoch's terms
};

// Runs the requested stage(s), as one of the ranks of a data-parallel job when mpirun started it
// (docs/scale-out.md; rank 0 writes the run folder). Throws mg::UsageError for a bad config / option, mg::Error for data
// problems and for a non-finite loss or gradient (on_nonfinite "stop"; the message names the
// epoch, step and term, and the last good checkpoint is untouched).
std::vector<StageSummary> train(const TrainOptions& opt);

// The validation identities for a training split (ascending identity indices), as described above.
std::vector<int> validation_identities(const std::vector<int>& train_identities, double fraction);

// What training holds out for validation: on an identity split the validation identities (above);
// on an expression split (prepare --test-expressions), where every subject is tested and so must
// train, the last ceil(fraction * n) of the n training expressions instead (at least 1, at most
// n - 1), every subject's meshes of them: model selection on expressions the network has not seen,
// as the test is.
struct ValidationSplit {
  std::vector<int> identities, expressions;  // ascending; one of the two is empty
};
ValidationSplit validation_split(const data::PreparedData& prep, double fraction);

}  // namespace mg::model
