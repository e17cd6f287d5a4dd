#include "models/train/train.hpp"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/npy.hpp"
#include "autograd/base/progress.hpp"
#include "layers/checkpoint.hpp"
#include "mesh/io.hpp"
#include "models/net/cheb_graph.hpp"
#include "models/train/run_lock.hpp"
#include "models/train/train_stage.hpp"

namespace fs = std::filesystem;

namespace mg::model {

std::vector<int> validation_identities(const std::vector<int>& train_ids, double fraction) {
  const int n = int(train_ids.size());
  if (n < 2)
    throw UsageError(msg("training needs at least 2 training identities (1 for validation), the data has ", n));
  int k = int(std::ceil(fraction * n));
  k = std::max(1, std::min(k, n - 1));
  return std::vector<int>(train_ids.end() - k, train_ids.end());
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(msg(path, ": cannot open"));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The run's fixed assets: config, reference mesh, normalisation. A run directory that already
// holds another config is refused (stages of one run must share one model).
void write_run_assets(const std::string& run, const nlohmann::json& resolved, const FeatureSource& src) {
  fs::create_directories(run);
  const std::string cfg_path = run + "/config.json";
  if (fs::exists(cfg_path)) {
    nlohmann::json old;
    try {
      old = nlohmann::json::parse(read_text(cfg_path));
    } catch (const nlohmann::json::exception&) {
      throw Error(msg(cfg_path, ": not valid JSON"));
    }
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
  mesh::write_mesh(run + "/reference.obj", ref);
  const auto& n = src.normalisation();
  const std::vector<int64_t> shape{src.vertices(), src.dim()};
  write_npy<double>(run + "/norm_min.npy", shape, n.min.data());
  write_npy<double>(run + "/norm_max.npy", shape, n.max.data());
  // Which prepared data the run was trained on, so `meshgrad eval --run RUN` needs no --prep.
  const nlohmann::json info{{"prep", fs::absolute(src.prep().dir()).lexically_normal().string()},
                            {"threads", omp_get_max_threads()}};
  write_file_atomic(run + "/run.json", info.dump(2) + "\n");
}

struct Resumable {
  int epoch = 0;  // epochs completed
  int64_t step = 0, skipped = 0;
  double best_val = std::numeric_limits<double>::infinity();
  int best_epoch = -1;
};

nn::CheckpointMeta make_meta(const std::string& stage, const Resumable& r, uint64_t seed, const nlohmann::json& cfg) {
  nn::CheckpointMeta m;
  // JSON has no infinity: before the first epoch best_val is absent (best_epoch -1).
  m.config = {{"stage", stage},          {"best_val", r.best_epoch >= 0 ? r.best_val : 0.0}, {"best_epoch", r.best_epoch},
              {"skipped", r.skipped},    {"run_config", cfg}};
  m.step = r.step;
  m.epoch = r.epoch;
  m.seed = seed;
  return m;
}

// Keeps the log lines of epochs < epoch (a resumed stage re-runs the rest).
std::vector<std::string> read_log(const std::string& path, int epoch) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("epoch") || !j["epoch"].is_number_integer())
      throw Error(msg(path, ": a line is not a log record: ", printable(line)));
    if (j["epoch"].get<int>() < epoch) lines.push_back(line);
  }
  return lines;
}

bool all_finite(const float* p, int64_t n) {
  for (int64_t i = 0; i < n; ++i)
    if (!std::isfinite(p[i])) return false;
  return true;
}

// The tensor a non-finite loss term came from: the first input of the batch with a non-finite
// value (and its prepared sample), or the network itself when the inputs are finite.
std::string nonfinite_source(const Batch<float>& b, const std::vector<Sample>& train, const std::vector<size_t>& order,
                             size_t first) {
  const std::pair<const char*, const ag::Tensor<float>*> inputs[] = {{"G", &b.G}, {"G_id", &b.G_id}, {"G_exp", &b.G_exp}};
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

// Shuffle of one epoch from its own generator (Fisher–Yates).
void shuffle(std::vector<size_t>& v, ag::Rng& rng) {
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[size_t(rng.uniform() * double(i)) % i]);
}

class Trainer {
 public:
  Trainer(const data::PreparedData& prep, const Config& cfg, std::string run, bool quiet)
      : prep_(prep), cfg_(cfg), resolved_(to_json(cfg)), run_(std::move(run)), quiet_(quiet),
        src_(prep, cfg.model.features),
        net_(cfg.model, make_cheb_graph<float>(prep.vertices(), prep.faces()), cfg.train),
        val_ids_(validation_identities(prep.train_identities(), cfg.train.validation_fraction)) {
    if (cfg.train.raw_loss) {
      const std::vector<float> s = src_.normalisation().scale();
      net_.set_loss_scale(ag::Tensor<float>::from({int64_t(s.size())}, s));
    }
    write_run_assets(run_, resolved_, src_);
  }

  StageSummary run(const std::string& name, size_t index, bool resume);

 private:
  const data::PreparedData& prep_;
  Config cfg_;
  nlohmann::json resolved_;
  std::string run_;
  bool quiet_;
  FeatureSource src_;
  DrNet<float> net_;
  std::vector<int> val_ids_;
};

StageSummary Trainer::run(const std::string& name, size_t index, bool resume) {
  const Stage stage = stage_from_name(name);
  const StageConfig& sc = cfg_.train.stages.at(name);
  const std::string dir = run_ + "/" + name, last = dir + "/last.safetensors", best = dir + "/best.safetensors",
                    log_path = dir + "/log.jsonl";
  fs::create_directories(dir);
  auto& store = net_.store();
  nn::Adam<float> adam(store, {sc.lr, cfg_.train.beta1, cfg_.train.beta2, cfg_.train.eps, 0.0});
  const std::string prefix = DrNet<float>::trainable_prefix(stage);
  if (!prefix.empty()) {
    adam.set_trainable("", false);
    adam.set_trainable(prefix, true);
  }
  for (auto& [module, wd] : sc.weight_decay) adam.set_weight_decay(module + ".", wd);
  Resumable r;
  if (resume && fs::exists(last)) {
    auto meta = nn::load_checkpoint(last, store, &adam);
    r.epoch = int(meta.epoch);
    r.step = meta.step;
    r.best_epoch = meta.config.value("best_epoch", -1);
    if (r.best_epoch >= 0) r.best_val = meta.config.value("best_val", r.best_val);
    r.skipped = meta.config.value("skipped", int64_t(0));
  } else if (index > 0) {
    const auto names = stage_names(cfg_.model);
    const std::string prev = run_ + "/" + names[index - 1] + "/best.safetensors";
    if (!fs::exists(prev)) throw UsageError(msg("stage ", name, " starts from ", prev, ", which does not exist: train stage ", names[index - 1], " first"));
    nn::load_checkpoint<float>(prev, store, nullptr);
  }
  std::vector<std::string> log_lines = resume ? read_log(log_path, r.epoch) : std::vector<std::string>{};

  const auto& aug = cfg_.train.augmented;
  const StageSamples samples = stage_samples(prep_, val_ids_, std::find(aug.begin(), aug.end(), name) != aug.end());
  if (samples.train.empty()) throw UsageError(msg("stage ", name, ": no training samples"));
  const bool augmented_expressions =
      cfg_.train.augmented_expressions &&
      std::any_of(samples.train.begin(), samples.train.end(), [](const Sample& s) { return s.augmented; });
  const size_t B = size_t(sc.batch), steps_per_epoch = (samples.train.size() + B - 1) / B;
  nn::StepDecay decay{sc.lr, sc.gamma, sc.every};
  const uint64_t seed = cfg_.train.seed;
  Progress progress("train " + name, quiet_);
  Batch<float> batch;
  std::map<std::string, double> train_terms, val_terms;
  double stage_seconds = 0;
  int64_t stage_steps = 0;

  const int first_epoch = r.epoch;  // r.epoch advances every epoch; the ETA counts from here
  for (int epoch = r.epoch; epoch < sc.epochs; ++epoch) {
    const auto t_epoch = Clock::now();
    adam.set_lr(decay.lr(epoch));
    ag::Rng rng = ag::Rng(seed).split(100 + index).split(uint64_t(epoch));  // the epoch's only randomness
    // The augmented identities' expressions come from a stream of their own, split off without
    // advancing rng, so the shuffle and ε of a run without them are the same draws.
    ag::Rng expression_rng = rng.split(1);
    const std::vector<Sample> epoch_samples = augmented_expressions
                                                  ? with_augmented_expressions(samples.train, expression_rng)
                                                  : samples.train;
    std::vector<size_t> order(samples.train.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    shuffle(order, rng);
    std::map<std::string, double> sums;
    double weight = 0, step_seconds = 0;
    for (size_t s = 0; s < steps_per_epoch; ++s) {
      const auto t_step = Clock::now();
      const size_t first = s * B, n = std::min(B, order.size() - first);
      pack_batch(src_, epoch_samples, order, first, n, batch);
      batch.eps_id = ag::randn<float>({int64_t(n), net_.latent_id()}, rng);
      if (net_.latent_exp()) batch.eps_exp = ag::randn<float>({int64_t(n), net_.latent_exp()}, rng);
      auto mean = mean_face_batch(src_, int64_t(n));
      store.zero_grad();
      Losses<float> L = net_.losses(stage, batch, mean);
      const std::pair<const char*, const Var<float>*> terms[] = {
          {"L_id", &L.L_id},   {"L_id_kld", &L.L_id_kld}, {"L_exp", &L.L_exp}, {"L_exp_kld", &L.L_exp_kld},
          {"L_rec", &L.L_rec}, {"L_dis", &L.L_dis},       {"L_total", &L.L_total}};
      std::string bad;
      for (auto& [tname, v] : terms)
        if (v->defined() && !std::isfinite(v->value()[0]) && bad.empty()) bad = tname;
      if (bad.empty()) {
        ag::backward(L.L_total);
        if (!all_finite(store.grads(), store.arena_size()))
          bad = "gradient of L_total in tensor " + nonfinite_gradient(store);
      } else {
        ag::clear_tape<float>();
        bad += " from " + nonfinite_source(batch, epoch_samples, order, first);
      }
      if (!bad.empty()) {
        if (!cfg_.train.skip_nonfinite)
          throw Error(msg("stage ", name, ": non-finite ", bad, " at epoch ", epoch, " step ", s, " (global step ",
                          r.step, "); stopped, the last good checkpoint ",
                          fs::exists(last) ? last : std::string("(none yet)"), " is kept"));
        ++r.skipped;
        continue;
      }
      adam.step();
      ++r.step;
      for (auto& [tname, v] : terms)
        if (v->defined()) sums[tname] += double(v->value()[0]) * double(n);
      weight += double(n);
      step_seconds += since(t_step);
      progress.update((double(epoch - first_epoch) + double(s + 1) / double(steps_per_epoch)) /
                          double(sc.epochs - first_epoch),
                      msg("epoch ", epoch + 1, "/", sc.epochs, "  step ", s + 1, "/", steps_per_epoch, "  loss ",
                          L.L_total.value()[0]));
    }
    train_terms.clear();
    for (auto& [k, v] : sums) train_terms[k] = v / std::max(weight, 1.0);
    val_terms = validation_terms(net_, stage, src_, samples.validation, int(std::max<size_t>(B, 4)));
    const double val = val_terms.at("objective"), seconds = since(t_epoch);
    const bool improved = val < r.best_val;
    nlohmann::json line = {{"epoch", epoch},          {"stage", name},           {"lr", adam.lr()},
                           {"train", train_terms},    {"val", val_terms},        {"seconds", seconds},
                           {"step_seconds", weight > 0 ? step_seconds / double(steps_per_epoch) : 0.0},
                           {"steps", r.step},         {"skipped", r.skipped},    {"best", improved}};
    log_lines.push_back(line.dump());
    std::string text;
    for (auto& l : log_lines) text += l + "\n";
    // Log first, then checkpoints: a crash in between re-runs this epoch on --resume, and the
    // re-run replaces this line (read_log keeps only epochs below the checkpoint's).
    write_file_atomic(log_path, text);
    r.epoch = epoch + 1;
    if (improved) {
      r.best_val = val;
      r.best_epoch = epoch;
      nn::save_checkpoint<float>(best, store, nullptr, make_meta(name, r, seed, resolved_));
    }
    nn::save_checkpoint(last, store, &adam, make_meta(name, r, seed, resolved_));
    stage_seconds += seconds;
    stage_steps += int64_t(steps_per_epoch);
    progress.finish_line(msg("epoch ", epoch + 1, "/", sc.epochs, "  train ", train_terms["L_total"], "  val ", val,
                             improved ? " *" : ""));
  }
  if (!fs::exists(best)) {  // zero epochs: the stage's start is its best
    nn::save_checkpoint<float>(best, store, nullptr, make_meta(name, r, seed, resolved_));
  }
  const auto names = stage_names(cfg_.model);
  // final is what users load: tmp + fsync + rename, so a kill mid-copy never leaves it truncated.
  if (name == names.back()) write_file_atomic(run_ + "/final.safetensors", read_bytes(best));

  StageSummary sum;
  sum.stage = name;
  sum.epochs = sc.epochs;
  sum.best_epoch = r.best_epoch;
  sum.best_val = r.best_val;
  sum.steps = r.step;
  sum.skipped_batches = r.skipped;
  sum.seconds = stage_seconds;
  sum.seconds_per_step = stage_steps ? stage_seconds / double(stage_steps) : 0;
  sum.last_train = train_terms;
  sum.last_val = val_terms;
  return sum;
}

}  // namespace

std::vector<StageSummary> train(const TrainOptions& opt) {
  if (opt.prep.empty() || opt.config_path.empty() || opt.out.empty())
    throw UsageError("train: --prep, --config and --out are required");
  Config cfg = load_config(opt.config_path);
  if (opt.has_seed) cfg.train.seed = opt.seed;
  const auto names = stage_names(cfg.model);
  std::vector<std::string> todo;
  if (opt.stage == "all") {
    todo = names;
  } else {
    if (std::find(names.begin(), names.end(), opt.stage) == names.end()) {
      std::string known;
      for (auto& n : names) known += " " + n;
      throw UsageError(msg("train: --stage '", printable(opt.stage), "' is not a stage of this model (stages:", known, ", all)"));
    }
    todo = {opt.stage};
  }
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
  data::PreparedData prep = data::PreparedData::open(opt.prep);
  check_training_memory(cfg, prep.vertices(), opt.config_path);
  const RunLock lock(opt.out);  // before the first write into RUN; refuses a second writer at once
  Trainer t(prep, cfg, opt.out, opt.quiet);
  std::vector<StageSummary> out;
  for (auto& name : todo) {
    const size_t index = size_t(std::find(names.begin(), names.end(), name) - names.begin());
    out.push_back(t.run(name, index, opt.resume));
  }
  return out;
}

}  // namespace mg::model
