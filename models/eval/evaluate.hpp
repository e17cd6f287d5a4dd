#pragma once
// `meshgrad eval` (docs/evaluation.md; paper §4.2-4.3 Table 1, §5 Figs 3-5): the trained model, its
// ablation runs and the bilinear / linear / PCA / FLAME-style baselines on the TEST identities of a prepared dataset.
//
//   EvalOptions o; o.runs = {"RUN", "RUN_wo_dr"}; o.baselines = {"bilinear", "linear"};
//   nlohmann::json metrics = run_eval(o);   // writes OUT/metrics.json, OUT/report.md, OUT/*.png
//
// Two alignment protocols, both reported (docs/evaluation.md): "authors" (their src/measurement.py,
// the paper's §4.2 numbers): each reconstruction rigidly aligned (Kabsch, rotation + translation)
// to its target over the front-face vertices and E_avd measured there; each identity / expression
// group aligned to its first mesh over all vertices before E_id / E_exp. "centroid": every mesh
// minus its own vertex centroid, all vertices, nothing else fitted. Each mean has a 95 % bootstrap
// interval over test identities.
// Units: the prepared meshes are in millimetres, so E_avd, E_id and E_exp are in mm; E_sed is
// relative (dimensionless), as in the paper's eq. (7)-(8).
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "mesh/types.hpp"
#include "models/data/loader.hpp"
#include "models/net/model_config.hpp"

namespace mg::eval {

// What report.html embeds: the page template (models/eval/report_template.html) and three.js, the CLI's
// build-time resources (cmake/ThreeJs.cmake). Every view is drawn by this copy: the page loads
// nothing from the network.
struct HtmlAssets {
  std::string_view page;            // the template, with @MESHGRAD_...@ placeholders
  std::string_view three_module;    // three.module.min.js (self-contained ES module)
  std::string_view orbit_controls;  // examples/jsm/controls/OrbitControls.js (imports "three")
  std::string_view three_version;   // e.g. "0.170.0"
};

struct EvalOptions {
  std::vector<std::string> runs;       // the first is "the trained model"; the rest are ablations
  std::string prep;                    // empty: the prep recorded in the first run
  std::vector<std::string> baselines;  // "bilinear", "linear", "pca", "flame" (docs/baselines.md)
  // The identity x expression baselines' ranks; 0: the first run's latent sizes (Table 2 gives the
  // linear models 8 + 8 beside a network of 4 + 4, as the paper's §4.4).
  int baseline_rank_id = 0, baseline_rank_exp = 0;
  std::string out;                     // empty: RUN/eval of the first run
  int figure_meshes = 4;               // test meshes shown in the decomposition / error figures
  int fit_codes = 0;                   // > 0: also the first run with codes fitted per test mesh (Adam steps)
  // What the fit minimises (TrainedModel::fit), a row each: the features' L1, the vertices' MSE.
  std::vector<model::FitLoss> fit_losses{model::FitLoss::Features};
  double fit_lr = 0.02;      // its Adam learning rate
  double fit_prior = 0;      // its prior weight (model::FitOptions::prior)
  bool on_training = false;  // evaluate on the identities the network trained on (diagnostic)
  bool quiet = false;
  // report.html's resources; null: eval writes everything else and says on stderr (unless quiet)
  // that report.html was skipped.
  const HtmlAssets* html = nullptr;
};

// One method's outputs on the test meshes (prep.test_meshes() order), centroids removed.
struct MethodOutputs {
  std::string label;       // Table 1 row name, e.g. "Ours w/o DR"
  std::string kind;        // "network", "bilinear", "linear", "pca", "flame"
  std::string source;      // run directory, or the baseline's description
  bool decomposes = true;  // false for the autoencoders (MeshAE) and PCA: no identity / expression meshes
  nlohmann::json config;   // what the method was configured with (run config, ranks)
  std::vector<mesh::Vertices> full, identity, expression;
  // Expression of mesh `source` on the identity of mesh `target` (both #V by 3, mm); empty if none.
  std::function<mesh::Vertices(const mesh::Vertices& source, const mesh::Vertices& target)> transfer;
};

// Every mesh minus its own centroid (#V by 3).
mesh::Vertices centred(const mesh::Vertices& V);

// The prep a run was trained on: "prep" of RUN/run.json if the run records it; otherwise throws
// mg::UsageError asking for --prep.
std::string recorded_prep(const std::string& run);

// Table 1 label of a run from its config: "Ours", "Ours w/o DR", "Ours w/o fusion",
// "Ours w/o DR & fusion" "MeshAE (COMA)" or "One-branch VAE".
std::string run_label(const std::string& run);

// Methods: a trained run (reads RUN, throws mg::Error naming the path when it is not a run) and
// the baselines, fitted on the identities `train_ids` (the ones the network trains on:
// baseline_identities) with the first run's latent sizes as ranks (PCA: below), clamped to the
// data. The baselines' labels carry the ranks used: "Bilinear (8 x 4)", "PCA (8)".
// fit.steps > 0: each test mesh's codes are the encoder's fitted to it (TrainedModel::fit),
// labelled "... (codes fitted to the features, N steps)" (", prior W" when fit.prior > 0).
MethodOutputs network_outputs(const std::string& run, const data::PreparedData& prep,
                              const model::FitOptions& fit = {});
MethodOutputs bilinear_outputs(const data::PreparedData& prep, const std::vector<int>& train_ids, int rank_id,
                               int rank_exp);
MethodOutputs linear_outputs(const data::PreparedData& prep, const std::vector<int>& train_ids, int rank_id,
                             int rank_exp);
// The FLAME-style model (docs/baselines.md) trained on train_ids with ranks (rank_id, rank_exp),
// clamped; each test mesh fitted (beta, psi, theta). Labelled "FLAME-style (trained here) (r_id x r_exp)".
MethodOutputs flame_outputs(const data::PreparedData& prep, const std::vector<int>& train_ids, int rank_id,
                            int rank_exp);
// Whole-face PCA of every training mesh (all expressions of train_ids) with `rank` components,
// clamped to the meshes - 1; each test mesh projected onto it. Labelled "PCA (k)" with the rank
// used, decomposes = false.
MethodOutputs pca_outputs(const data::PreparedData& prep, const std::vector<int>& train_ids, int rank);
// run_eval's PCA rank for `runs` (reads their configs): the latent_ae of the first run that is an
// autoencoder, else the first run's latent_id + latent_exp. *from, if given, says which
// ("latent_ae of RUN", "latent_id + latent_exp of RUN").
int pca_rank(const std::vector<std::string>& runs, std::string* from = nullptr);

// The identities the network's gradient steps see: prep's training identities minus the
// validation identities training holds out (model::validation_identities with `fraction`).
std::vector<int> baseline_identities(const data::PreparedData& prep, double validation_fraction);

// Training tensor of the baselines, 3V by (|ids| * E): column i * E + j = mesh (ids[i], expression
// j), flattened x0 y0 z0 x1 ... (mm). fwh: E = the expressions. coma (no grid): column i * E is
// identity i's neutral and the next E - 1 its other training meshes in PREP order; throws mg::Error
// naming two identities with different numbers of training meshes.
Eigen::MatrixXd training_tensor(const data::PreparedData& prep, const std::vector<int>& ids);
int tensor_expressions(const Eigen::MatrixXd& T, size_t identities);  // E of a training_tensor

// Bootstrap intervals (docs/evaluation.md): test identities resampled with replacement, the same
// draws for every metric and method, percentile interval at `level`.
struct Bootstrap {
  int resamples = 2000;
  uint64_t seed = 2019;
  double level = 0.95;
};
using Interval = std::array<double, 2>;  // {lo, hi}
// resamples rows of n identity slots in [0, n), deterministic in the seed.
std::vector<std::vector<int>> bootstrap_draws(int n, const Bootstrap& b);
// Percentile interval of a set of bootstrap statistics (linear interpolation between order
// statistics): {q((1 - level)/2), q((1 + level)/2)}.
Interval percentile_interval(std::vector<double> stats, double level);
// The statistic is the mean of `values` over the items of the drawn slots (owner[k] = slot of
// item k, counted once per time it is drawn). A constant sample gives exactly {c, c}.
Interval grouped_mean_interval(const std::vector<double>& values, const std::vector<int>& owner,
                               const std::vector<std::vector<int>>& draws, double level);
// E_exp: groups[e] = {(slot, index into parts)} of expression e; per draw, each expression's
// spread (paper eq. 9) over its drawn meshes counted with multiplicity, then the mean over the
// expressions that have a drawn mesh.
Interval expression_spread_interval(const std::vector<mesh::Vertices>& parts,
                                    const std::vector<std::vector<std::pair<int, int>>>& groups,
                                    const std::vector<std::vector<int>>& draws, double level);

// The two protocols of metrics.json.
enum class Protocol { Authors, Centroid };
const char* protocol_key(Protocol p);  // "authors", "centroid"

// One method's metrics under one protocol: {E_avd, E_sed, E_id, E_exp}, each {mean, median,
// ci95: [lo, hi], values[] (per test mesh / identity / expression)}, E_avd and E_sed with
// per_identity[] (mean over each test identity's meshes), E_id / E_exp with groups[] (names);
// E_id / E_exp null when the method does not decompose.
nlohmann::json protocol_metrics(const MethodOutputs& m, const data::PreparedData& prep, Protocol p,
                                const std::vector<std::vector<int>>& draws, double level);

// The metrics object of one method: label, kind, source, config and both protocols.
nlohmann::json method_metrics(const MethodOutputs& m, const data::PreparedData& prep, const Bootstrap& b = {});

// metrics.json "protocols": what each protocol aligns and over which vertices (the front face's
// size, or that PREP has no mask and the authors' protocol uses every vertex); and "bootstrap".
nlohmann::json protocol_description(const data::PreparedData& prep, const Bootstrap& b);

// Linearity diagnostic (docs/evaluation.md): relative residuals of bilinear fits at the given
// ranks, at (50, 25) and at full rank, and of the additive fit a_i + b_j, on the training tensor
// of `train_ids` and on the test identities' meshes.
nlohmann::json linearity_diagnostic(const data::PreparedData& prep, const std::vector<int>& train_ids, int rank_id,
                                    int rank_exp);

// The data description block of metrics.json.
nlohmann::json data_description(const data::PreparedData& prep);

// The meshes of the figures (models/eval/evaluate_figure_meshes.hpp): shared by the PNGs and report.html.
struct FigureMeshes;

// Figures into out_dir: one PNG per section of `figures`, and the loss curves of each run.
// Returns {"files": {"name": file}, "transfer": figures.transfer}.
nlohmann::json write_figures(const FigureMeshes& figures, const std::vector<MethodOutputs>& methods,
                             const std::vector<std::string>& runs, const std::string& out_dir);

// report.html: the figures' meshes (decomposition, reconstruction error, transfer) as 3D views
// the reader rotates and zooms, cameras linked per section, error maps in the colour map of the
// PNGs with a colour bar in mm; below them report_md's headings, tables and lists as HTML.
std::string render_html_report(const FigureMeshes& figures, const std::string& report_md, const HtmlAssets& assets);

// report.md rendered from metrics.json alone (every number in it is read from that file).
std::string render_report(const nlohmann::json& metrics);

// The whole command: metrics.json, figures, report.md. Returns the metrics object.
nlohmann::json run_eval(const EvalOptions& opt);

}  // namespace mg::eval
