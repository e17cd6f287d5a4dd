// The eval command's driver: methods, metrics.json (both protocols, baselines, linearity), report.
#include <cstdio>
#include <filesystem>
#include <map>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/json_file.hpp"
#include "autograd/base/progress.hpp"
#include "mesh/metrics.hpp"
#include "mesh/spatial_edge_difference.hpp"
#include "models/eval/evaluate.hpp"
#include "models/eval/evaluate_figure_meshes.hpp"
#include "models/net/model_config.hpp"
#include "models/train/run_files.hpp"
#include "models/train/run_log.hpp"

namespace fs = std::filesystem;

namespace mg::eval {

nlohmann::json data_description(const data::PreparedData& prep) {
  std::vector<std::string> train, test;
  for (int i : prep.train_identities()) train.push_back(prep.identity_names()[size_t(i)]);
  for (int i : prep.test_identities()) test.push_back(prep.identity_names()[size_t(i)]);
  std::vector<std::string> held_out;
  for (int e : prep.test_expressions()) held_out.push_back(prep.expression_names()[size_t(e)]);
  return {{"prep", fs::absolute(prep.dir()).lexically_normal().string()},
          {"layout", prep.layout()},
          {"identities", prep.identities()},
          {"expressions", prep.expressions()},
          {"meshes", prep.meshes()},
          {"train_identities", train},
          {"test_identities", test},
          {"test_expressions", held_out},  // empty: an identity split; else these expressions are the test meshes
          {"train_meshes", prep.train_meshes().size()},
          {"test_meshes", prep.test_meshes().size()},
          {"augmented_identities", prep.augmented()},
          {"vertices", prep.vertices()},
          {"faces", prep.faces().rows()},
          {"units", "mm (E_avd, E_id, E_exp); E_sed is relative (dimensionless)"},
          {"front_face_vertices", prep.front_face().size()},
          {"alignment", "two protocols, see \"protocols\": authors' (Kabsch over the front face) and centroid"}};
}

namespace {

// Loss curves of a run: per stage, the train L_total and validation objective per epoch.
nlohmann::json training_curves(const std::string& run) {
  nlohmann::json out = nlohmann::json::object();
  for (const model::StageCurves& s : model::training_curves(run))
    out[s.stage] = {{"train_L_total", s.train_L_total}, {"val_objective", s.val_objective}};
  return out;
}

}  // namespace

// As many numbers per face as the model PCA stands beside: COMA's paper compares its autoencoder
// with a PCA of the same size.
int pca_rank(const std::vector<std::string>& runs, std::string* from) {
  if (runs.empty()) throw UsageError("eval: at least one --run is required");
  for (auto& r : runs) {
    const model::Config c = model::load_config(model::run_files::in_run(r, model::run_files::kConfig));
    if (c.model.autoencoder()) {
      if (from) *from = "latent_ae of " + r;
      return c.model.latent_ae;
    }
  }
  const model::Config c = model::load_config(model::run_files::in_run(runs[0], model::run_files::kConfig));
  if (from) *from = "latent_id + latent_exp of " + runs[0];
  return c.model.latent_id + c.model.latent_exp;
}

nlohmann::json run_eval(const EvalOptions& opt) {
  if (opt.runs.empty()) throw UsageError("eval: at least one --run is required");
  for (auto& b : opt.baselines)
    if (b != "bilinear" && b != "linear" && b != "pca" && b != "flame")
      throw UsageError(msg("eval: --baselines: unknown baseline '", b, "' (expected bilinear, linear, pca, flame)"));
  std::vector<std::string> labels;
  for (auto& r : opt.runs) labels.push_back(run_label(r));  // validates every run before any work
  const std::string prep_dir = opt.prep.empty() ? recorded_prep(opt.runs[0]) : opt.prep;
  const std::string out = opt.out.empty() ? opt.runs[0] + "/eval" : opt.out;
  const model::Config c0 = model::load_config(model::run_files::in_run(opt.runs[0], model::run_files::kConfig));
  const data::PreparedData opened = data::PreparedData::open(prep_dir);
  // The identities the network's gradient steps saw (training minus validation): the baselines'
  // fitting set, and with on_training also the evaluated set, so every method is measured on its
  // own training data.
  const std::vector<int> fit_ids = baseline_identities(opened, c0.train.validation_fraction);
  const data::PreparedData prep = opt.on_training ? opened.with_test_identities(fit_ids) : opened;
  fs::create_directories(out);

  Progress progress("eval", opt.quiet);
  std::vector<MethodOutputs> methods;
  for (size_t i = 0; i < opt.runs.size(); ++i) {
    progress.update(double(i) / double(opt.runs.size() + opt.baselines.size()), msg("run ", opt.runs[i]));
    methods.push_back(network_outputs(opt.runs[i], prep));
  }
  // After the runs, so that methods[i] is still run i: the first run with its codes fitted to each
  // test mesh, the analysis-by-synthesis counterpart of the baselines' per-mesh fits.
  if (opt.fit_codes > 0 && methods[0].decomposes)
    for (model::FitLoss loss : opt.fit_losses) {
      progress.update(0.5, msg("run ", opt.runs[0], ", codes fitted"));
      methods.push_back(network_outputs(opt.runs[0], prep, {opt.fit_codes, opt.fit_lr, loss, opt.fit_prior}));
    }
  // Baselines on equal terms: the first run's latent sizes as ranks (Table 1: 50 / 25 for all
  // methods; PCA: pca_rank) and exactly the identities its gradient steps saw (training minus
  // validation).
  const int rid = opt.baseline_rank_id > 0 ? opt.baseline_rank_id : c0.model.autoencoder() ? 50 : c0.model.latent_id;
  const int rexp = opt.baseline_rank_exp > 0 ? opt.baseline_rank_exp
                   : c0.model.autoencoder()  ? 25
                                             : c0.model.latent_exp;
  std::string pca_from;
  const int rpca = pca_rank(opt.runs, &pca_from);
  for (auto& b : opt.baselines) {
    progress.update(double(methods.size()) / double(opt.runs.size() + opt.baselines.size()), msg("baseline ", b));
    if (b == "bilinear") methods.push_back(bilinear_outputs(prep, fit_ids, rid, rexp));
    else if (b == "linear") methods.push_back(linear_outputs(prep, fit_ids, rid, rexp));
    else if (b == "flame") methods.push_back(flame_outputs(prep, fit_ids, rid, rexp));
    else {
      methods.push_back(pca_outputs(prep, fit_ids, rpca));
      methods.back().config["requested_from"] = pca_from;
    }
  }
  // Two runs with one configuration get their directory names appended, so rows stay distinct.
  std::map<std::string, int> seen;
  for (auto& m : methods) seen[m.label]++;
  for (auto& m : methods)
    if (seen[m.label] > 1 && m.kind == "network") m.label += " (" + fs::path(m.source).filename().string() + ")";

  const Bootstrap boot;
  nlohmann::json metrics = {{"data", data_description(prep)},
                            {"protocols", protocol_description(prep, boot)},
                            {"methods", nlohmann::json::array()}};
  metrics["data"]["evaluated_on"] = opt.on_training                   ? "training identities"
                                    : prep.test_expressions().empty() ? "test identities"
                                                                      : "held-out expressions";
  for (auto& m : methods) metrics["methods"].push_back(method_metrics(m, prep, boot));
  std::vector<std::string> fit_names;
  for (int i : fit_ids) fit_names.push_back(prep.identity_names()[size_t(i)]);
  metrics["baselines"] = {{"identities", fit_names},
                          {"requested_rank_id", rid},
                          {"requested_rank_exp", rexp},
                          {"requested_rank_pca", rpca},
                          {"requested_rank_pca_from", pca_from},
                          {"validation_fraction", c0.train.validation_fraction},
                          {"rule", "training identities minus the validation identities of the first run's config"}};
  if (prep.grid()) {
    progress.update(0.85, "linearity");
    metrics["linearity"] = linearity_diagnostic(prep, fit_ids, rid, rexp);
  } else {
    metrics["linearity"] = nullptr;
  }
  const bool flame_style =
      std::any_of(methods.begin(), methods.end(), [](const MethodOutputs& m) { return m.kind == "flame"; });
  metrics["flame"] = flame_style ? "FLAME (Li et al. 2017) itself is licence-gated and not available here; its row is "
                                   "the FLAME-style model trained on the baselines' identities (docs/baselines.md)."
                                 : "FLAME (Li et al. 2017) is not evaluated: its model is licence-gated and not "
                                   "available here (--baselines flame trains a FLAME-style stand-in).";
  nlohmann::json runs = nlohmann::json::array();
  for (size_t i = 0; i < opt.runs.size(); ++i)
    runs.push_back({{"run", opt.runs[i]}, {"label", methods[i].label}, {"curves", training_curves(opt.runs[i])}});
  metrics["runs"] = runs;
  progress.update(0.9, "figures");
  const FigureMeshes figures = figure_meshes(methods, prep, opt.runs, opt.figure_meshes);
  metrics["figures"] = write_figures(figures, methods, opt.runs, out);
  write_file_atomic(out + "/metrics.json", metrics.dump(2) + "\n");
  // The report is rendered from the file just written, never from the in-memory numbers.
  const std::string report = render_report(read_json_file(out + "/metrics.json", "the metrics.json just written"));
  write_file_atomic(out + "/report.md", report);
  if (opt.html) write_file_atomic(out + "/report.html", render_html_report(figures, report, *opt.html));
  else if (!opt.quiet)
    std::fprintf(stderr, "eval: report.html not written: this build has no three.js (npm was missing or failed when "
                         "CMake configured it; scripts/install-deps.sh installs npm, then reconfigure)\n");
  progress.finish_line(msg("report at ", out, "/report.md"));
  return metrics;
}

}  // namespace mg::eval
