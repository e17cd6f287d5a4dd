#pragma once
// The configuration of a model and its training (configs/*.json), one struct per section.
// Every number of docs/model.md is here with the paper's value as the default; parse_config() reads
// a JSON file strictly (JsonFields: unknown keys, wrong types and impossible values are
// mg::UsageError naming the file and the dotted key), to_json() writes the resolved config that
// a run directory keeps (RUN/config.json), so that parse_config(to_json(c)) == c.
//
//   {
//     "model": { "variant": "disentangled" | "branch_vae" | "coma", "features": "dr" | "euclidean",
//                "fusion": true, "latent_id": 50, "latent_exp": 25, "latent_ae": 75,
//                "cheb_order": 3, "enc_channels": [128, 64, 64, 64], "id_bottleneck": 3,
//                "exp_bottleneck": 1, "hidden": 300, "fusion_pre": [256, 128],
//                "fusion_residual": 3, "fusion_post": [64], "init_seed": 1,
//                "coma_filters": [16, 16, 16, 32], "sampling_factor": 4 },
//     "train": { "seed": 1, "batch": 1, "validation_fraction": 0.1, "alpha_id_kld": 1e-5,
//                "alpha_exp_kld": 1e-5, "on_nonfinite": "stop" | "skip", "augmented": ["id"],
//                "augmented_expressions": true, "augmented_expression_offset": "mean_face" | "own_neutral",
//                "loss_units": "normalised" | "raw",
//                "adam": { "beta1": 0.9, "beta2": 0.999, "eps": 1e-8 },
//                "stages": { "id": {"epochs": 50, "lr": 1e-4, "gamma": 0.6, "every": 10, "batch": 1,
//                                   "weight_decay": {"id": 0}, "vertex_loss": 0,
//                                   "optimizer": "adam" | "sgd", "momentum": 0.9}, "exp": ..., "fusion": ...,
//                                   "e2e": ..., "ae": ... } }
//   }
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace mg::model {

// Documented maxima (docs/reliability.md): far above any face model, low enough that a typo (a
// digit too many) is refused by name before it reaches the allocator.
constexpr int kMaxWidth = 4096;      // every channel width, hidden, latent and bottleneck
constexpr int kMaxChebOrder = 32;    // cheb_order (K)
constexpr int kMaxResidual = 64;     // fusion_residual
constexpr int kMaxEpochs = 1000000;  // epochs and every
constexpr int kMaxBatch = 65536;     // batch

// Disentangled: the paper's network. BranchVae: one of its VAE branches as a whole-face autoencoder.
// Coma: Ranjan et al.'s convolutional mesh autoencoder (ECCV 2018; models/net/coma.hpp), Table 1's MeshAE.
enum class Variant { Disentangled, BranchVae, Coma };
enum class FeatureKind { DR, Euclidean };
// What fitting codes to a mesh minimises (TrainedModel::fit, eval --fit-loss).
enum class FitLoss { Features, Vertices };
// Codes fitted to a mesh (TrainedModel::fit; eval --fit-codes, --fit-lr, --fit-loss, --fit-prior).
struct FitOptions {
  int steps = 0;     // Adam steps from the encoder's codes; 0: the encoder's codes
  double lr = 0.02;  // Adam learning rate
  FitLoss loss = FitLoss::Features;
  // Weight of the codes' mean squared distance from the encoder's, added to the loss: a Gaussian
  // prior centred on the encoder's code (docs/evaluation.md, "A prior on the fitted codes").
  double prior = 0;
};

// The training stages (paper §3.3, docs/model.md): the identity branch, the expression branch,
// the fusion net, end to end; the autoencoders' one stage. kStages is the one list
// of their names: configs, run folders (RUN/<name>/), logs and --stage use these.
enum class Stage { Id, Exp, Fusion, E2E, AE };
struct StageName {
  Stage stage;
  const char* name;
};
inline constexpr StageName kStages[] = {
    {Stage::Id, "id"}, {Stage::Exp, "exp"}, {Stage::Fusion, "fusion"}, {Stage::E2E, "e2e"}, {Stage::AE, "ae"}};

constexpr const char* stage_name(Stage s) {
  for (const StageName& n : kStages)
    if (n.stage == s) return n.name;
  return "?";
}
Stage stage_from_name(const std::string& name);  // UsageError listing kStages for an unknown name

struct ModelConfig {
  Variant variant = Variant::Disentangled;
  FeatureKind features = FeatureKind::DR;
  bool fusion = true;  // false: G = Ḡ + D_id + D_exp (the "w/o fusion" ablation)
  int latent_id = 50, latent_exp = 25, latent_ae = 75;
  int cheb_order = 3;                              // K
  std::vector<int> enc_channels{128, 64, 64, 64};  // ChebConv widths before the bottleneck ChebConv
  int id_bottleneck = 3, exp_bottleneck = 1;       // channels of the last encoder ChebConv
  int hidden = 300;                                // the dense layer around the latent
  std::vector<int> fusion_pre{256, 128};           // ChebConv widths before the residual blocks
  int fusion_residual = 3;                         // residual ChebConv blocks at width fusion_pre.back()
  std::vector<int> fusion_post{64};                // widths after them (then -> d, tanh)
  uint64_t init_seed = 1;                          // Glorot initialisation
  // coma: the encoder's ChebConv widths, one mesh level each (each followed by down-sampling by
  // sampling_factor; the decoder mirrors them), and the hierarchy's reduction per level.
  std::vector<int> coma_filters{16, 16, 16, 32};
  int sampling_factor = 4;

  int feature_dim() const { return features == FeatureKind::DR ? 9 : 3; }  // d
  // One autoencoder on the whole face (branch_vae, coma): no identity / expression decomposition.
  bool autoencoder() const { return variant != Variant::Disentangled; }
};

enum class OptimizerKind { Adam, Sgd };

struct StageConfig {
  int epochs = 50;
  double lr = 1e-4, gamma = 0.6;
  int every = 10;  // lr x gamma every `every` epochs
  int batch = 1;
  // L2 weight decay per module trained in this stage, by parameter-name prefix "id", "exp",
  // "fusion": Adam's gradient becomes g + wd·p (torch.optim.Adam's convention; the authors' Keras
  // term λ Σ w² is wd = 2λ). Absent modules get 0. docs/model.md "Weight decay".
  std::map<std::string, double> weight_decay;
  // Weight of the stage's vertex term: each of its L1 terms (L_id, L_exp, L_rec) also on the
  // decoded vertex positions, mean |p(Ĝ) − p(G)| in the data's units (mm). 0, the paper's
  // losses, leaves it out; DR features only. docs/model.md "Vertex loss".
  double vertex_loss = 0;
  // "optimizer": Adam (train.adam's betas) or SGD with momentum (COMA's optimiser); both use the
  // step decay above and the weight decays as an L2 term. docs/model.md "Optimisers".
  OptimizerKind optimizer = OptimizerKind::Adam;
  double momentum = 0.9;  // sgd only
};

struct TrainConfig {
  uint64_t seed = 1;
  double validation_fraction = 0.1;  // of the training identities (at least 1), for "best"
  double alpha_id_kld = 1e-5, alpha_exp_kld = 1e-5;
  bool skip_nonfinite = false;  // "on_nonfinite": "stop" (default) or "skip"
  // The stages that also train on the augmented identities ("augmented": a list of stage names;
  // true = ["id"], false = []; the autoencoders' default is []). The authors' code uses them in the identity, fusion and end-to-end
  // stages (docs/model.md "Augmented identities").
  std::vector<std::string> augmented{stage_name(Stage::Id)};
  // Each augmented identity is shown with a random training expression added in DR space (its
  // DR + M_exp − Ḡ of a random training mesh's expression target), its neutral as the target, as
  // the authors train the identity branch; false: shown as a neutral face (input = target).
  bool augmented_expressions = true;
  // "augmented_expression_offset": which DR offset carries that expression. "mean_face" (the
  // default, the authors'): M_exp − Ḡ of the drawn training mesh k, one offset per expression;
  // "own_neutral": G(k) − G_id(k), mesh k's own offset from its identity's neutral, so the
  // augmented identities see the training performers' own variation of every expression
  // (docs/model.md "Identity stage"; measured in docs/evaluation.md "Sweep").
  bool augmented_offset_own = false;
  // "loss_units": "normalised" (L1 of the [−0.9, 0.9] features) or "raw" (L1 in the features'
  // own units, DR units or mm, as the authors' losses; docs/model.md "Loss units").
  bool raw_loss = false;
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  std::map<std::string, StageConfig> stages;  // by stage name, every stage of the variant present
};

struct Config {
  ModelConfig model;
  TrainConfig train;
};

// The stages of a variant, in training order: disentangled: id, exp, fusion (when on), e2e;
// branch_vae and coma: ae.
std::vector<Stage> stages(const ModelConfig& m);
std::vector<std::string> stage_names(const ModelConfig& m);

Config parse_config(const nlohmann::json& j, const std::string& file);
Config load_config(const std::string& path);  // reads the file, then parse_config
nlohmann::json to_json(const Config& c);

// What training this config on a mesh of `vertices` vertices needs, estimated before anything
// is allocated: parameters (float32 value, gradient, Adam m and v) and the activations of the
// largest batch on the tape.
struct TrainingSize {
  double parameters = 0, bytes = 0;
  int batch = 1;
};
TrainingSize training_size(const Config& c, int64_t vertices);
// Throws mg::UsageError naming `file`, the estimated size and the machine's memory when the
// estimate exceeds physical memory.
void check_training_memory(const Config& c, int64_t vertices, const std::string& file);

const char* to_string(FeatureKind k);
const char* to_string(Variant v);

}  // namespace mg::model
