#pragma once
// `meshgrad eval` (SPEC §6-§7, paper §4.2-4.3 Table 1, §5 Figs 3-5): the trained model, its
// ablation runs and the bilinear / linear baselines on the TEST identities of a prepared dataset.
//
//   EvalOptions o; o.runs = {"RUN", "RUN_wo_dr"}; o.baselines = {"bilinear", "linear"};
//   nlohmann::json metrics = run_eval(o);   // writes OUT/metrics.json, OUT/report.md, OUT/*.png
//
// Alignment (docs/evaluation.md): every mesh — original, reconstruction, identity and expression
// mesh, of every method — is compared after subtracting its own vertex centroid. DR decode fixes
// only the centroid (to the reference's), so translation is the one gauge that is not learnt; no
// rotation or scale is fitted, so a model that tilts or shrinks a face is charged for it.
// Units: the prepared meshes are in millimetres, so E_avd, E_id and E_exp are in mm; E_sed is
// relative (dimensionless), as in the paper's eq. (7)-(8).
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "mesh/types.hpp"
#include "models/loader.hpp"

namespace mg::eval {

struct EvalOptions {
  std::vector<std::string> runs;       // the first is "the trained model"; the rest are ablations
  std::string prep;                    // empty: the prep recorded in the first run
  std::vector<std::string> baselines;  // "bilinear", "linear"
  std::string out;                     // empty: RUN/eval of the first run
  int figure_meshes = 4;               // test meshes shown in the decomposition / error figures
  bool quiet = false;
};

// One method's outputs on the test meshes (prep.test_meshes() order), centroids removed.
struct MethodOutputs {
  std::string label;       // Table 1 row name, e.g. "Ours w/o DR"
  std::string kind;        // "network", "bilinear", "linear"
  std::string source;      // run directory, or the baseline's description
  bool decomposes = true;  // false for MeshAE: no identity / expression meshes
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
// "Ours w/o DR & fusion" or "MeshAE".
std::string run_label(const std::string& run);

// Methods: a trained run (reads RUN, throws mg::Error naming the path when it is not a run) and
// the baselines, fitted on prep's training identities with the first run's latent sizes.
MethodOutputs network_outputs(const std::string& run, const data::PreparedData& prep);
MethodOutputs bilinear_outputs(const data::PreparedData& prep, int rank_id, int rank_exp);
MethodOutputs linear_outputs(const data::PreparedData& prep, int rank_id, int rank_exp);

// The metrics object of one method (SPEC §6): per-mesh E_avd / E_sed, per-group E_id / E_exp,
// with mean and median of each ("E_id"/"E_exp" are null when the method does not decompose).
nlohmann::json method_metrics(const MethodOutputs& m, const data::PreparedData& prep);

// The data description block of metrics.json.
nlohmann::json data_description(const data::PreparedData& prep);

// Figures into out_dir; returns {"name": file} of each PNG written. Needs methods[0] to be the
// trained model; the bilinear method (if any) appears in the transfer figure.
nlohmann::json write_figures(const std::vector<MethodOutputs>& methods, const data::PreparedData& prep,
                             const std::vector<std::string>& runs, const std::string& out_dir, int n_meshes);

// report.md rendered from metrics.json alone (every number in it is read from that file).
std::string render_report(const nlohmann::json& metrics);

// The whole command: metrics.json, figures, report.md. Returns the metrics object.
nlohmann::json run_eval(const EvalOptions& opt);

}  // namespace mg::eval
