#include "models/train/trainer.hpp"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <filesystem>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/json_file.hpp"
#include "autograd/base/npy.hpp"
#include "autograd/base/read_file.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/io.hpp"
#include "models/net/cheb_graph.hpp"
#include "models/train/run_files.hpp"
#include "models/train/rank_step.hpp"
#include "models/train/run_log.hpp"

namespace fs = std::filesystem;

namespace mg::model {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

bool all_finite(const float* p, int64_t n) {
  for (int64_t i = 0; i < n; ++i)
    if (!std::isfinite(p[i])) return false;
  return true;
}

// The tensor a non-finite loss term came from: the first input of the batch with a non-finite
// value (and its prepared sample), or the network itself when the inputs are finite.
std::string nonfinite_source(const Batch<float>& b, const std::vector<Sample>& train, const std::vector<size_t>& order,
                             size_t first) {
  const std::pair<const char*, const ag::Tensor<float>*> inputs[] = {
      {"G", &b.G}, {"G_id", &b.G_id}, {"G_exp", &b.G_exp}};
  for (auto& [name, t] : inputs) {
    if (t->numel() == 0) continue;
    const int64_t row = t->numel() / t->shape()[0];
    for (int64_t i = 0; i < t->numel(); ++i)
      if (!std::isfinite(t->data()[i])) {
        const Sample& smp = train[order[first + size_t(i / row)]];
        return msg("input tensor ", name, " (", smp.augmented ? "augmented identity " : "prepared mesh ", smp.index,
                   ", value ", i % row, ")");
      }
  }
  return "the network's output (the input batch is finite)";
}

// The first parameter whose gradient holds a non-finite value.
std::string nonfinite_gradient(const nn::ParamStore<float>& store) {
  for (auto& e : store.entries())
    if (!all_finite(store.grads() + e.offset, e.numel)) return e.name;
  return "?";
}

// Every loss term by name, L_total last.
using Terms = std::pair<const char*, const Var<float>*>;
std::vector<Terms> loss_terms(const Losses<float>& L) {
  return {{"L_id", &L.L_id},   {"L_id_kld", &L.L_id_kld}, {"L_exp", &L.L_exp},           {"L_exp_kld", &L.L_exp_kld},
          {"L_rec", &L.L_rec}, {"L_dis", &L.L_dis},       {"L_vertices", &L.L_vertices}, {"L_total", &L.L_total}};
}

// The run's fixed assets: config, reference mesh, normalisation, the record of the prepared data.
// A run directory that already holds another config is refused (stages of one run share one model).
void write_run_assets(const std::string& run, const nlohmann::json& resolved, const FeatureSource& src,
                      const mesh::MeshHierarchy* hierarchy) {
  using namespace run_files;
  fs::create_directories(run);
  const std::string cfg_path = in_run(run, kConfig);
  if (fs::exists(cfg_path)) {
    const nlohmann::json old = read_json_file(cfg_path, "the run's configuration, as meshgrad train writes it");
    // Epoch counts may grow (resume an interrupted run with its full count); nothing else may change.
    auto strip = [](nlohmann::json j) {
      for (auto& [k, s] : j["train"]["stages"].items()) s.erase("epochs");
      return j;
    };
    if (strip(old) != strip(resolved))
      throw UsageError(msg(cfg_path, " holds a different configuration than the one given; use a new --out"));
  }
  write_file_atomic(cfg_path, resolved.dump(2) + "\n");
  mesh::Mesh ref;
  ref.V = src.prep().reference();
  ref.F = src.prep().faces();
  mesh::write_mesh(in_run(run, kReference), ref);
  const auto& n = src.normalisation();
  const std::vector<int64_t> shape{src.vertices(), src.dim()};
  write_npy<double>(in_run(run, kNormMin), shape, n.min.data());
  write_npy<double>(in_run(run, kNormMax), shape, n.max.data());
  // Written once: a resumed run keeps (and has checked, run_hierarchy) the hierarchy it began with.
  if (hierarchy && !fs::exists(in_run(run, kHierarchy))) mesh::save_hierarchy(*hierarchy, in_run(run, kHierarchy));
  // Which prepared data the run was trained on, so `meshgrad eval --run RUN` needs no --prep.
  const nlohmann::json info{{"prep", fs::absolute(src.prep().dir()).lexically_normal().string()},
                            {"threads", omp_get_max_threads()},
                            {"ranks", nn::dist::Comm::world().size()}};
  write_file_atomic(in_run(run, kRecord), info.dump(2) + "\n");
}

}  // namespace

Trainer::Trainer(const data::PreparedData& prep, const Config& cfg, std::string run, bool quiet, RankOptions ranks)
    : prep_(prep),
      cfg_(cfg),
      resolved_(to_json(cfg)),
      run_(std::move(run)),
      quiet_(quiet || nn::dist::Comm::world().rank() != 0),
      comm_(nn::dist::Comm::world()),
      src_(prep, cfg.model.features, scaling_of(cfg.model)),
      hierarchy_(cfg.model.variant == Variant::Coma
                     ? run_hierarchy(run_, cfg.model, prep.reference(), prep.faces(), /*build=*/true)
                     : nullptr),
      net_(cfg.model, make_cheb_graph<float>(prep.vertices(), prep.faces()), cfg.train,
           hierarchy_ ? ComaGraphs<float>::from(*hierarchy_) : nullptr),
      val_(validation_split(prep, cfg.train.validation_fraction)),
      ranks_(ranks) {
  if (cfg.train.raw_loss) {
    const std::vector<float> s = src_.normalisation().scale();
    net_.set_loss_scale(ag::Tensor<float>::from({int64_t(s.size())}, s));
  }
  if (net_.vertex_loss()) {  // the decode of the run's reference, as TrainedModel decodes
    auto decoder = std::make_shared<const mesh::DrDecoder>(mesh::make_dr_reference(prep.reference(), prep.faces()));
    net_.set_positions(std::make_shared<const DecodedPositions<float>>(decoder, src_.normalisation().scale(),
                                                                       src_.normalisation().centre()));
  }
  if (writer()) write_run_assets(run_, resolved_, src_, hierarchy_.get());
  check_same_run(comm_, resolved_.dump(), net_.store().arena_size(), prep.meshes(), prep.vertices(), prep.augmented());
  if (comm_.distributed()) sync_ = std::make_unique<nn::dist::GradSync>(net_.store(), comm_);
}

nn::CheckpointMeta Trainer::meta(const std::string& stage, const Resumable& r) const {
  nn::CheckpointMeta m;
  // JSON has no infinity: before the first epoch best_val is absent (best_epoch -1).
  m.config = {{"stage", stage},
              {"best_val", r.best_epoch >= 0 ? r.best_val : 0.0},
              {"best_epoch", r.best_epoch},
              {"skipped", r.skipped},
              {"run_config", resolved_}};
  m.step = r.step;
  m.epoch = r.epoch;
  m.seed = cfg_.train.seed;
  return m;
}

// The stage trains its own module only (the whole net for e2e and ae), with its weight decays.
void Trainer::configure(nn::Adam<float>& adam, Stage stage, const StageConfig& sc) const {
  const std::string prefix = DrNet<float>::trainable_prefix(stage);
  if (!prefix.empty()) {
    adam.set_trainable("", false);
    adam.set_trainable(prefix, true);
  }
  for (auto& [module, wd] : sc.weight_decay) adam.set_weight_decay(module + ".", wd);
}

// The stage's own last checkpoint on --resume, else the previous stage's best (the first stage
// starts from the initialisation).
Resumable Trainer::start(const std::string& name, size_t index, bool resume, nn::Adam<float>& adam) {
  Resumable r;
  auto& store = net_.store();
  // A sharded optimiser is loaded whole on rank 0, then each rank takes its segment.
  std::unique_ptr<nn::Adam<float>> whole;
  if (adam.sharded() && writer()) whole = std::make_unique<nn::Adam<float>>(store, adam.config());
  if (writer()) r = read_start(name, index, resume, whole ? *whole : adam);
  if (!comm_.distributed()) return r;
  comm_.broadcast(&r, sizeof r, 0);
  comm_.broadcast(store.values(), store.arena_size() * int64_t(sizeof(float)), 0);
  if (adam.sharded()) {
    nn::dist::scatter_adam(whole.get(), adam, comm_, sync_->shard_offsets());
  } else {
    comm_.broadcast(adam.m().data(), adam.m().numel() * int64_t(sizeof(float)), 0);
    comm_.broadcast(adam.v().data(), adam.v().numel() * int64_t(sizeof(float)), 0);
    comm_.broadcast(adam.steps().data(), int64_t(adam.steps().size() * sizeof(int64_t)), 0);
  }
  return r;
}

Resumable Trainer::read_start(const std::string& name, size_t index, bool resume, nn::Adam<float>& adam) {
  Resumable r;
  const std::string last = run_files::in_stage(run_, name, run_files::kLast);
  auto& store = net_.store();
  if (resume && fs::exists(last)) {
    auto m = nn::load_checkpoint(last, store, &adam);
    r.epoch = int(m.epoch);
    r.step = m.step;
    r.best_epoch = m.config.value("best_epoch", -1);
    if (r.best_epoch >= 0) r.best_val = m.config.value("best_val", r.best_val);
    r.skipped = m.config.value("skipped", int64_t(0));
  } else if (index > 0) {
    const std::string before = stage_names(cfg_.model)[index - 1];
    const std::string prev = run_files::in_stage(run_, before, run_files::kBest);
    if (!fs::exists(prev))
      throw UsageError(
          msg("stage ", name, " starts from ", prev, ", which does not exist: train stage ", before, " first"));
    nn::load_checkpoint<float>(prev, store, nullptr);
  }
  return r;
}

struct Trainer::Epoch {
  std::map<std::string, double> terms;  // the sample-weighted mean of every loss term
  double weight = 0, step_seconds = 0;  // samples stepped on; seconds in the steps
  size_t steps = 0;
};

// One epoch's gradient steps. Its randomness is Rng(seed).split(100 + stage).split(epoch) only: the
// shuffle, then the VAE noise batch by batch; the augmented identities' expressions come from a
// stream split off without advancing it, so a run without them draws the same shuffle and noise.
Trainer::Epoch Trainer::train_epoch(const std::string& name, size_t index, int epoch, const StageSamples& samples,
                                    nn::Adam<float>& adam, Resumable& r, Progress& progress, int first_epoch) {
  const Stage stage = stage_from_name(name);
  const StageConfig& sc = cfg_.train.stages.at(name);
  auto& store = net_.store();
  ag::Rng rng = ag::Rng(cfg_.train.seed).split(100 + index).split(uint64_t(epoch));
  ag::Rng expression_rng = rng.split(1);
  const bool augmented_expressions =
      cfg_.train.augmented_expressions &&
      std::any_of(samples.train.begin(), samples.train.end(), [](const Sample& s) { return s.augmented; });
  const std::vector<Sample> epoch_samples =
      augmented_expressions ? with_augmented_expressions(samples.train, expression_rng, cfg_.train.augmented_offset_own)
                            : samples.train;
  const std::vector<size_t> order = epoch_order(samples.train.size(), rng);
  const size_t B = size_t(sc.batch);
  Epoch e;
  e.steps = (order.size() + B - 1) / B;
  std::map<std::string, double> sums;
  Batch<float> batch;
  for (size_t s = 0; s < e.steps; ++s) {
    const auto t_step = Clock::now();
    const size_t first = s * B, n = std::min(B, order.size() - first);
    // This rank's part of the global batch; the noise is drawn for the whole batch on every rank,
    // so the generator advances as in one process and each sample gets the same ε.
    const Part part = rank_part(n, comm_.rank(), comm_.size());
    const ag::Tensor<float> eps_id = ag::randn<float>({int64_t(n), net_.latent_id()}, rng);
    const ag::Tensor<float> eps_exp =
        net_.latent_exp() ? ag::randn<float>({int64_t(n), net_.latent_exp()}, rng) : ag::Tensor<float>();
    store.zero_grad();
    Losses<float> L;
    const std::vector<Terms> terms = loss_terms(L);         // points into L, which the forward fills
    std::vector<double> local(terms.size(), std::nan(""));  // NaN: undefined in this stage
    std::string bad;
    if (part.count > 0) {
      pack_batch(src_, epoch_samples, order, first + part.begin, part.count, batch);
      batch.eps_id = part_rows(eps_id, part);
      if (net_.latent_exp()) batch.eps_exp = part_rows(eps_exp, part);
      auto mean = mean_face_batch(src_, int64_t(part.count));
      L = net_.losses(stage, batch, mean);
      for (size_t t = 0; t < terms.size(); ++t) {
        if (!terms[t].second->defined()) continue;
        local[t] = double(terms[t].second->value()[0]);
        if (!std::isfinite(local[t]) && bad.empty()) bad = terms[t].first;
      }
      if (!bad.empty()) bad += " from " + nonfinite_source(batch, epoch_samples, order, first + part.begin);
    }
    bad = agree(comm_, bad);
    if (bad.empty()) {
      if (sync_) sync_->begin(double(part.count) / double(n));
      if (part.count > 0) ag::backward(L.L_total, sync_ ? sync_->hook() : nullptr);
      std::string grad_bad;
      if (sync_) grad_bad = sync_->reduce();
      else if (!all_finite(store.grads(), store.arena_size())) grad_bad = nonfinite_gradient(store);
      bad = agree(comm_, grad_bad.empty() ? "" : "gradient of L_total in tensor " + grad_bad);
    } else {
      ag::clear_tape<float>();
    }
    if (!bad.empty()) {
      const std::string last = run_files::in_stage(run_, name, run_files::kLast);
      if (!cfg_.train.skip_nonfinite) {
        const std::string what = msg("stage ", name, ": non-finite ", bad, " at epoch ", epoch, " step ", s,
                                     " (global step ", r.step, "); stopped, the last good checkpoint ",
                                     fs::exists(last) ? last : std::string("(none yet)"), " is kept");
        if (comm_.distributed()) throw nn::dist::AgreedError(what);
        throw Error(what);
      }
      ++r.skipped;
      continue;
    }
    if (sync_ && adam.sharded()) {  // ZeRO stage 1: update this rank's shard, then share it
      adam.step();
      sync_->allgather_values();
    } else {
      if (sync_) sync_->allgather_grads();
      adam.step();
    }
    ++r.step;
    if (sync_ && ranks_.check_replicas) check_replicas(comm_, store.values(), store.arena_size(), r.step);
    const std::vector<double> global = global_terms(comm_, local, part.count, n);
    for (size_t t = 0; t < terms.size(); ++t)
      if (!std::isnan(global[t])) sums[terms[t].first] += global[t] * double(n);
    e.weight += double(n);
    e.step_seconds += since(t_step);
    progress.update(
        (double(epoch - first_epoch) + double(s + 1) / double(e.steps)) / double(sc.epochs - first_epoch),
        msg("epoch ", epoch + 1, "/", sc.epochs, "  step ", s + 1, "/", e.steps, "  loss ", float(global.back())));
  }
  for (auto& [k, v] : sums) e.terms[k] = v / std::max(e.weight, 1.0);
  return e;
}

// A stage without epochs keeps its start as its best; the last stage's best becomes final, what
// users load (tmp + fsync + rename, so a kill mid-copy never leaves it truncated).
void Trainer::finish_stage(const std::string& name, const Resumable& r) {
  if (!writer()) return;
  const std::string best = run_files::in_stage(run_, name, run_files::kBest);
  if (!fs::exists(best)) nn::save_checkpoint<float>(best, net_.store(), nullptr, meta(name, r));
  if (name == stage_names(cfg_.model).back())
    write_file_atomic(run_files::in_run(run_, run_files::kFinal), read_file(best));
}

// Rank 0 writes; a sharded optimiser's m and v are gathered first, so the file is the same
// whatever the rank count.
void Trainer::save_last(const std::string& name, const nn::Adam<float>& adam, const Resumable& r) {
  const std::string last = run_files::in_stage(run_, name, run_files::kLast);
  if (!adam.sharded()) {
    if (writer()) nn::save_checkpoint(last, net_.store(), &adam, meta(name, r));
    return;
  }
  std::unique_ptr<nn::Adam<float>> whole;
  if (writer()) whole = std::make_unique<nn::Adam<float>>(net_.store(), adam.config());
  nn::dist::gather_adam(adam, whole.get(), comm_, sync_->shard_offsets());
  if (writer()) nn::save_checkpoint(last, net_.store(), whole.get(), meta(name, r));
}

StageSummary Trainer::run(const std::string& name, size_t index, bool resume) {
  const Stage stage = stage_from_name(name);
  const StageConfig& sc = cfg_.train.stages.at(name);
  const std::string best = run_files::in_stage(run_, name, run_files::kBest),
                    last = run_files::in_stage(run_, name, run_files::kLast),
                    log_path = run_files::in_stage(run_, name, run_files::kLog);
  if (writer()) fs::create_directories(run_ + "/" + name);
  const bool shard = sync_ && ranks_.shard_optimizer;
  nn::AdamConfig oc{sc.lr, cfg_.train.beta1, cfg_.train.beta2, cfg_.train.eps, 0.0};
  oc.rule = sc.optimizer == OptimizerKind::Sgd ? nn::OptimizerRule::Sgd : nn::OptimizerRule::Adam;
  oc.momentum = sc.momentum;
  nn::Adam<float> adam(net_.store(), oc, shard ? sync_->shard_begin() : 0, shard ? sync_->shard_end() : -1);
  configure(adam, stage, sc);
  if (sync_) sync_->set_active(adam);  // only the stage's trainable parameters' gradients are averaged
  Resumable r = start(name, index, resume, adam);
  // A resumed stage keeps the log records of the epochs its checkpoint holds and re-runs the rest.
  std::vector<std::string> log_lines;
  if (resume && writer())
    for (const LogRecord& rec : read_log(log_path))
      if (rec.epoch < r.epoch) log_lines.push_back(rec.text);

  const auto& aug = cfg_.train.augmented;
  const StageSamples samples =
      stage_samples(prep_, val_.identities, std::find(aug.begin(), aug.end(), name) != aug.end(), val_.expressions);
  if (samples.train.empty()) throw UsageError(msg("stage ", name, ": no training samples"));
  nn::StepDecay decay{sc.lr, sc.gamma, sc.every};
  Progress progress("train " + name, quiet_);
  StageSummary sum;
  int64_t stage_steps = 0;
  const int first_epoch = r.epoch;  // r.epoch advances every epoch; the ETA counts from here
  for (int epoch = r.epoch; epoch < sc.epochs; ++epoch) {
    const auto t_epoch = Clock::now();
    adam.set_lr(decay.lr(epoch));
    const Epoch e = train_epoch(name, index, epoch, samples, adam, r, progress, first_epoch);
    sum.last_train = e.terms;
    sum.last_val = validation_terms(net_, stage, src_, samples.validation, int(std::max<size_t>(sc.batch, 4)), comm_);
    const double val = sum.last_val.at("objective"), seconds = since(t_epoch);
    const bool improved = val < r.best_val;
    nlohmann::json line = {{"epoch", epoch},
                           {"stage", name},
                           {"lr", adam.lr()},
                           {"train", e.terms},
                           {"val", sum.last_val},
                           {"seconds", seconds},
                           {"step_seconds", e.weight > 0 ? e.step_seconds / double(e.steps) : 0.0},
                           {"steps", r.step},
                           {"skipped", r.skipped},
                           {"best", improved}};
    log_lines.push_back(line.dump());
    std::string text;
    for (auto& l : log_lines) text += l + "\n";
    // Log first, then checkpoints: a crash in between re-runs this epoch on --resume, and the
    // re-run replaces this line (the resume keeps only epochs below the checkpoint's).
    if (writer()) write_file_atomic(log_path, text);
    r.epoch = epoch + 1;
    if (improved) {
      r.best_val = val;
      r.best_epoch = epoch;
      if (writer()) nn::save_checkpoint<float>(best, net_.store(), nullptr, meta(name, r));
    }
    save_last(name, adam, r);
    sum.seconds += seconds;
    stage_steps += int64_t(e.steps);
    progress.finish_line(msg("epoch ", epoch + 1, "/", sc.epochs, "  train ", sum.last_train["L_total"], "  val ", val,
                             improved ? " *" : ""));
  }
  finish_stage(name, r);
  sum.stage = name;
  sum.epochs = sc.epochs;
  sum.best_epoch = r.best_epoch;
  sum.best_val = r.best_val;
  sum.steps = r.step;
  sum.skipped_batches = r.skipped;
  sum.seconds_per_step = stage_steps ? sum.seconds / double(stage_steps) : 0;
  return sum;
}

}  // namespace mg::model
