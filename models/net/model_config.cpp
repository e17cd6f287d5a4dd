#include "models/net/model_config.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"
#include "autograd/base/json_fields.hpp"
#include "autograd/base/json_file.hpp"

namespace mg::model {

const char* to_string(FeatureKind k) { return k == FeatureKind::DR ? "dr" : "euclidean"; }
const char* to_string(Variant v) {
  switch (v) {
    case Variant::Disentangled: return "disentangled";
    case Variant::BranchVae: return "branch_vae";
    case Variant::Coma: return "coma";
  }
  return "?";
}

Stage stage_from_name(const std::string& name) {
  std::string known;
  for (const StageName& n : kStages) {
    if (name == n.name) return n.stage;
    known += msg(known.empty() ? "" : ", ", n.name);
  }
  throw UsageError(msg("unknown stage '", printable(name), "' (expected one of ", known, ")"));
}

std::vector<Stage> stages(const ModelConfig& m) {
  if (m.autoencoder()) return {Stage::AE};
  if (m.fusion) return {Stage::Id, Stage::Exp, Stage::Fusion, Stage::E2E};
  return {Stage::Id, Stage::Exp, Stage::E2E};
}

std::vector<std::string> stage_names(const ModelConfig& m) {
  std::vector<std::string> out;
  for (Stage s : stages(m)) out.push_back(stage_name(s));
  return out;
}

namespace {

std::vector<int> positive_list(JsonFields& f, const std::string& key, std::vector<int> fallback, bool allow_empty) {
  auto v = f.get(key, fallback);
  bool ok = allow_empty || !v.empty();
  for (int c : v) ok = ok && c > 0 && c <= kMaxWidth;
  f.check(ok, key, msg(allow_empty ? "an array" : "a non-empty array", " of integers in [1, ", kMaxWidth, "]"));
  return v;
}

int positive(JsonFields& f, const std::string& key, int fallback, int max) {
  int v = f.get(key, fallback);
  f.check(v > 0 && v <= max, key, msg("an integer in [1, ", max, "]"));
  return v;
}

ModelConfig parse_model(JsonFields f) {
  ModelConfig m;
  std::string variant = f.get<std::string>("variant", "disentangled");
  // "meshae" named the one-branch autoencoder before COMA's network took Table 1's MeshAE row.
  f.check(variant != "meshae", "variant",
          "\"coma\" for Table 1's MeshAE (COMA's network), or \"branch_vae\" for what \"meshae\" was (one VAE "
          "branch as a whole-face autoencoder)");
  f.check(variant == "disentangled" || variant == "branch_vae" || variant == "coma", "variant",
          "\"disentangled\", \"branch_vae\" or \"coma\"");
  m.variant = variant == "branch_vae" ? Variant::BranchVae : variant == "coma" ? Variant::Coma : Variant::Disentangled;
  std::string feat = f.get<std::string>("features", m.autoencoder() ? "euclidean" : "dr");
  f.check(feat == "dr" || feat == "euclidean", "features", "\"dr\" or \"euclidean\"");
  m.features = feat == "dr" ? FeatureKind::DR : FeatureKind::Euclidean;
  // COMA reconstructs vertex positions normalised per vertex (docs/model.md "COMA").
  f.check(m.variant != Variant::Coma || m.features == FeatureKind::Euclidean, "features",
          "\"euclidean\" for the coma variant");
  m.fusion = f.get("fusion", m.variant == Variant::Disentangled);
  f.check(!(m.fusion && m.autoencoder()), "fusion", msg("false for the ", variant, " variant"));
  m.latent_id = positive(f, "latent_id", m.latent_id, kMaxWidth);
  m.latent_exp = positive(f, "latent_exp", m.latent_exp, kMaxWidth);
  m.latent_ae = positive(f, "latent_ae", m.latent_ae, kMaxWidth);
  m.cheb_order = positive(f, "cheb_order", m.variant == Variant::Coma ? 6 : m.cheb_order, kMaxChebOrder);
  m.enc_channels = positive_list(f, "enc_channels", m.enc_channels, false);
  m.id_bottleneck = positive(f, "id_bottleneck", m.id_bottleneck, kMaxWidth);
  m.exp_bottleneck = positive(f, "exp_bottleneck", m.exp_bottleneck, kMaxWidth);
  m.hidden = positive(f, "hidden", m.hidden, kMaxWidth);
  m.fusion_pre = positive_list(f, "fusion_pre", m.fusion_pre, false);
  m.fusion_residual = f.get("fusion_residual", m.fusion_residual);
  f.check(m.fusion_residual >= 0 && m.fusion_residual <= kMaxResidual, "fusion_residual",
          msg("an integer in [0, ", kMaxResidual, "]"));
  m.fusion_post = positive_list(f, "fusion_post", m.fusion_post, true);
  int64_t seed = f.get<int64_t>("init_seed", 1);
  f.check(seed >= 0, "init_seed", "an integer >= 0");
  m.init_seed = uint64_t(seed);
  const bool coma = m.variant == Variant::Coma;
  for (const char* key : {"coma_filters", "sampling_factor"})
    f.check(coma || !f.has(key), key, "absent unless \"variant\" is \"coma\"");
  m.coma_filters = positive_list(f, "coma_filters", m.coma_filters, false);
  m.sampling_factor = f.get("sampling_factor", m.sampling_factor);
  f.check(m.sampling_factor >= 2 && m.sampling_factor <= 64, "sampling_factor", "an integer in [2, 64]");
  f.finish();
  return m;
}

// modules: the parameter-name prefixes of the variant ("id", "exp", "fusion" or "ae"), the keys
// weight_decay may have. dr: the model's features are DR (vertex_loss decodes them).
StageConfig parse_stage(JsonFields f, const StageConfig& d, const std::vector<std::string>& modules, bool dr) {
  StageConfig s;
  s.epochs = f.get("epochs", d.epochs);
  f.check(s.epochs >= 0 && s.epochs <= kMaxEpochs, "epochs", msg("an integer in [0, ", kMaxEpochs, "]"));
  s.lr = f.get("lr", d.lr);
  f.check(s.lr > 0 && s.lr < 1, "lr", "a learning rate in (0, 1)");
  s.gamma = f.get("gamma", d.gamma);
  f.check(s.gamma > 0 && s.gamma <= 1, "gamma", "a decay factor in (0, 1]");
  s.every = positive(f, "every", d.every, kMaxEpochs);
  s.batch = positive(f, "batch", d.batch, kMaxBatch);
  {
    auto w = f.section("weight_decay");
    for (const std::string& module : modules) {
      const double wd = w.get(module, 0.0);
      w.check(wd >= 0 && wd < 1, module, "a weight decay in [0, 1)");
      if (wd > 0) s.weight_decay[module] = wd;
    }
    w.finish();
  }
  const std::string opt = f.get<std::string>("optimizer", "adam");
  f.check(opt == "adam" || opt == "sgd", "optimizer", "\"adam\" or \"sgd\"");
  s.optimizer = opt == "sgd" ? OptimizerKind::Sgd : OptimizerKind::Adam;
  s.momentum = f.get("momentum", d.momentum);
  f.check(s.momentum >= 0 && s.momentum < 1, "momentum", "a momentum in [0, 1)");
  f.check(s.optimizer == OptimizerKind::Sgd || !f.has("momentum"), "momentum",
          "absent unless \"optimizer\" is \"sgd\"");
  s.vertex_loss = f.get("vertex_loss", 0.0);
  f.check(s.vertex_loss >= 0 && s.vertex_loss <= 1e6, "vertex_loss", "a weight in [0, 1e6]");
  f.check(s.vertex_loss == 0 || dr, "vertex_loss",
          "0 with model.features \"euclidean\" (its L1 terms are on the vertices already)");
  f.finish();
  return s;
}

TrainConfig parse_train(JsonFields f, const ModelConfig& m) {
  TrainConfig t;
  const auto names = stage_names(m);
  int64_t seed = f.get<int64_t>("seed", 1);
  f.check(seed >= 0, "seed", "an integer >= 0");
  t.seed = uint64_t(seed);
  StageConfig defaults;
  defaults.batch = positive(f, "batch", 1, kMaxBatch);
  t.validation_fraction = f.get("validation_fraction", t.validation_fraction);
  f.check(t.validation_fraction > 0 && t.validation_fraction < 1, "validation_fraction", "a fraction in (0, 1)");
  t.alpha_id_kld = f.get("alpha_id_kld", t.alpha_id_kld);
  f.check(t.alpha_id_kld >= 0, "alpha_id_kld", "a number >= 0");
  t.alpha_exp_kld = f.get("alpha_exp_kld", t.alpha_exp_kld);
  f.check(t.alpha_exp_kld >= 0, "alpha_exp_kld", "a number >= 0");
  std::string nf = f.get<std::string>("on_nonfinite", "stop");
  f.check(nf == "stop" || nf == "skip", "on_nonfinite", "\"stop\" or \"skip\"");
  t.skip_nonfinite = nf == "skip";
  // Default (and true): the identity stage, as in the paper (§3.4); the autoencoders have none by default.
  const std::vector<std::string> id_stage =
      m.variant == Variant::Disentangled ? std::vector<std::string>{stage_name(Stage::Id)} : std::vector<std::string>{};
  if (f.is_boolean("augmented")) {
    t.augmented = f.get("augmented", true) ? id_stage : std::vector<std::string>{};
  } else {
    t.augmented = f.get("augmented", id_stage);
    for (auto& s : t.augmented)
      f.check(std::find(names.begin(), names.end(), s) != names.end(), "augmented",
              "true, false or a list of this model's stage names");
  }
  t.augmented_expressions = f.get("augmented_expressions", t.augmented_expressions);
  const std::string offset = f.get<std::string>("augmented_expression_offset", "mean_face");
  f.check(offset == "mean_face" || offset == "own_neutral", "augmented_expression_offset",
          "\"mean_face\" or \"own_neutral\"");
  t.augmented_offset_own = offset == "own_neutral";
  const std::string units = f.get<std::string>("loss_units", "normalised");
  f.check(units == "normalised" || units == "raw", "loss_units", "\"normalised\" or \"raw\"");
  t.raw_loss = units == "raw";
  {
    auto a = f.section("adam");
    t.beta1 = a.get("beta1", t.beta1);
    a.check(t.beta1 >= 0 && t.beta1 < 1, "beta1", "a number in [0, 1)");
    t.beta2 = a.get("beta2", t.beta2);
    a.check(t.beta2 >= 0 && t.beta2 < 1, "beta2", "a number in [0, 1)");
    t.eps = a.get("eps", t.eps);
    a.check(t.eps > 0, "eps", "a positive number");
    a.finish();
  }
  auto st = f.section("stages");
  std::vector<std::string> modules;  // every stage but e2e trains a module of its own name
  for (Stage s : stages(m))
    if (s != Stage::E2E) modules.push_back(stage_name(s));
  for (auto& n : names) t.stages[n] = parse_stage(st.section(n), defaults, modules, m.features == FeatureKind::DR);
  // A stage of another variant is a mistake worth naming (e.g. "fusion" with fusion off).
  st.finish();
  f.finish();
  return t;
}

}  // namespace

Config parse_config(const nlohmann::json& j, const std::string& file) {
  JsonFields root(j, file);
  Config c;
  c.model = parse_model(root.section("model"));
  c.train = parse_train(root.section("train"), c.model);
  root.get<std::string>("comment", "");  // free text for humans
  root.finish();
  return c;
}

Config load_config(const std::string& path) {
  return parse_config(read_json_file(path, "a model configuration (configs/*.json, docs/model.md)", Blame::Usage),
                      path);
}

nlohmann::json to_json(const Config& c) {
  const ModelConfig& m = c.model;
  nlohmann::json model = {{"variant", to_string(m.variant)},
                          {"features", to_string(m.features)},
                          {"fusion", m.fusion},
                          {"latent_id", m.latent_id},
                          {"latent_exp", m.latent_exp},
                          {"latent_ae", m.latent_ae},
                          {"cheb_order", m.cheb_order},
                          {"enc_channels", m.enc_channels},
                          {"id_bottleneck", m.id_bottleneck},
                          {"exp_bottleneck", m.exp_bottleneck},
                          {"hidden", m.hidden},
                          {"fusion_pre", m.fusion_pre},
                          {"fusion_residual", m.fusion_residual},
                          {"fusion_post", m.fusion_post},
                          {"init_seed", m.init_seed}};
  if (m.variant == Variant::Coma) {
    model["coma_filters"] = m.coma_filters;
    model["sampling_factor"] = m.sampling_factor;
  }
  const TrainConfig& t = c.train;
  nlohmann::json stages = nlohmann::json::object();
  for (auto& [name, s] : t.stages) {
    stages[name] = {{"epochs", s.epochs}, {"lr", s.lr}, {"gamma", s.gamma}, {"every", s.every}, {"batch", s.batch}};
    if (!s.weight_decay.empty()) stages[name]["weight_decay"] = s.weight_decay;
    if (s.vertex_loss > 0) stages[name]["vertex_loss"] = s.vertex_loss;
    if (s.optimizer == OptimizerKind::Sgd) {
      stages[name]["optimizer"] = "sgd";
      stages[name]["momentum"] = s.momentum;
    }
  }
  nlohmann::json train = {{"seed", t.seed},
                          {"validation_fraction", t.validation_fraction},
                          {"alpha_id_kld", t.alpha_id_kld},
                          {"alpha_exp_kld", t.alpha_exp_kld},
                          {"on_nonfinite", t.skip_nonfinite ? "skip" : "stop"},
                          {"augmented", t.augmented},
                          {"augmented_expressions", t.augmented_expressions},
                          {"augmented_expression_offset", t.augmented_offset_own ? "own_neutral" : "mean_face"},
                          {"loss_units", t.raw_loss ? "raw" : "normalised"},
                          {"adam", {{"beta1", t.beta1}, {"beta2", t.beta2}, {"eps", t.eps}}},
                          {"stages", stages}};
  return {{"model", model}, {"train", train}};
}

namespace {

// Parameters of one ChebConv in -> out (theta K·in·out, bias at most one per vertex and channel).
double cheb_params(double K, double in, double out, double V) { return K * in * out + V * out; }

}  // namespace

TrainingSize training_size(const Config& c, int64_t vertices) {
  const ModelConfig& m = c.model;
  const double V = double(vertices), d = m.feature_dim(), K = m.cheb_order, H = m.hidden;
  TrainingSize t;
  double widths = 0;  // Σ channels over the layers: the activations of one mesh are V times it
  auto branch = [&](double bottleneck, double latent) {
    double in = d;
    for (int w : m.enc_channels) {
      t.parameters += cheb_params(K, in, w, V);
      widths += w;
      in = w;
    }
    t.parameters += cheb_params(K, in, bottleneck, V) + bottleneck * V * H + H  // Dense cV -> hidden
                    + 2 * (H * latent + latent) + (latent * H + H) + (H * d * V + d * V);
    widths += bottleneck + 2 * d;
  };
  if (m.variant == Variant::Coma) {
    // Level l has about V / factor^l vertices; the activations of one mesh are Σ_l V_l · width_l
    // (both the encoder's and the mirrored decoder's), kept here as an equivalent Σ widths at V.
    double in = d, Vl = V, scale = 1;
    for (int w : m.coma_filters) {
      t.parameters += 2 * (K * in * w + w);  // the encoder's layer and the decoder's mirror
      widths += 2 * w * scale;
      in = w;
      Vl = std::ceil(Vl / m.sampling_factor);
      scale /= m.sampling_factor;
    }
    t.parameters += 2 * (Vl * in * m.latent_ae) + m.latent_ae + Vl * in + K * m.coma_filters.front() * d;
    widths += d;
  } else if (m.variant == Variant::BranchVae) {
    branch(m.id_bottleneck, m.latent_ae);
  } else {
    branch(m.id_bottleneck, m.latent_id);
    branch(m.exp_bottleneck, m.latent_exp);
    if (m.fusion) {
      double in = 2 * d;
      std::vector<int> ws = m.fusion_pre;
      ws.insert(ws.end(), size_t(m.fusion_residual), m.fusion_pre.back());
      ws.insert(ws.end(), m.fusion_post.begin(), m.fusion_post.end());
      ws.push_back(int(d));
      for (int w : ws) {
        t.parameters += cheb_params(K, in, w, V);
        widths += w;
        in = w;
      }
    }
  }
  for (auto& [name, s] : c.train.stages) t.batch = std::max(t.batch, s.batch);
  // float32: value, gradient and two Adam moments per parameter; per layer and mesh of a batch the
  // K Chebyshev terms, the output and its gradient stay on the tape.
  t.bytes = 4.0 * (4.0 * t.parameters + double(t.batch) * V * widths * (K + 2.0) * 2.0);
  return t;
}

void check_training_memory(const Config& c, int64_t vertices, const std::string& file) {
  const TrainingSize t = training_size(c, vertices);
  const double memory = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGE_SIZE));
  if (memory > 0 && t.bytes > memory)
    throw UsageError(msg(file, ": this model needs about ", t.bytes / 1e9, " GB to train on ", vertices, " vertices (",
                         t.parameters, " parameters, batch ", t.batch, "), more than this machine's ", memory / 1e9,
                         " GB of memory; reduce model.hidden, the channel widths or the batch"));
}

}  // namespace mg::model
