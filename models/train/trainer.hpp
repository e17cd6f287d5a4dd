#pragma once
// The trainer behind train(): one model, one run folder, the stages run one at a time (paper §3.3,
// docs/model.md "Stages"). Each stage starts from its checkpoint (--resume) or the previous stage's
// best, steps over its samples epoch by epoch, validates, logs and checkpoints after every epoch.
// Under mpirun every rank runs a Trainer: each takes its part of every global batch and of the
// validation set, the gradients are averaged (layers/dist/grad_sync.hpp), and rank 0 alone reads
// and writes the run folder (docs/scale-out.md).
#include <limits>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "autograd/base/progress.hpp"
#include "layers/checkpoint.hpp"
#include "layers/dist/grad_sync.hpp"
#include "models/data/loader.hpp"
#include "models/net/dr_net.hpp"
#include "models/train/feature_source.hpp"
#include "models/train/run_hierarchy.hpp"
#include "models/train/train.hpp"
#include "models/train/train_stage.hpp"

namespace mg::model {

// What a stage's checkpoint carries from one epoch to the next (and across a resume).
struct Resumable {
  int epoch = 0;  // epochs completed
  int64_t step = 0, skipped = 0;
  double best_val = std::numeric_limits<double>::infinity();
  int best_epoch = -1;
};

// How the ranks of a data-parallel run share the work (docs/scale-out.md).
struct RankOptions {
  bool shard_optimizer = false;  // ZeRO stage 1: Adam's m and v for this rank's shard only
  bool check_replicas = false;   // after every step, every rank's parameters against rank 0's
};

class Trainer {
 public:
  // Writes the run's fixed assets (config, reference, normalisation, record) into run.
  Trainer(const data::PreparedData& prep, const Config& cfg, std::string run, bool quiet, RankOptions ranks = {});

  StageSummary run(const std::string& name, size_t index, bool resume);

 private:
  struct Epoch;  // one epoch's training terms and timings

  void configure(nn::Adam<float>& adam, Stage stage, const StageConfig& sc) const;
  Resumable start(const std::string& name, size_t index, bool resume, nn::Adam<float>& adam);
  Resumable read_start(const std::string& name, size_t index, bool resume, nn::Adam<float>& adam);
  Epoch train_epoch(const std::string& name, size_t index, int epoch, const StageSamples& samples,
                    nn::Adam<float>& adam, Resumable& r, Progress& progress, int first_epoch);
  void finish_stage(const std::string& name, const Resumable& r);
  void save_last(const std::string& name, const nn::Adam<float>& adam, const Resumable& r);
  bool writer() const { return comm_.rank() == 0; }
  nn::CheckpointMeta meta(const std::string& stage, const Resumable& r) const;

  const data::PreparedData& prep_;
  Config cfg_;
  nlohmann::json resolved_;
  std::string run_;
  bool quiet_;
  nn::dist::Comm& comm_;
  FeatureSource src_;
  std::shared_ptr<const mesh::MeshHierarchy> hierarchy_;  // the coma variant's (run_hierarchy.hpp)
  DrNet<float> net_;
  ValidationSplit val_;
  RankOptions ranks_;
  std::unique_ptr<nn::dist::GradSync> sync_;  // when there is more than one rank
};

}  // namespace mg::model
