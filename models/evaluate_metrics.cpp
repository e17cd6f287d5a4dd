// Table 1's numbers (SPEC §6) and the eval command's driver.
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "autograd/atomic_file.hpp"
#include "autograd/error.hpp"
#include "autograd/progress.hpp"
#include "mesh/metrics.hpp"
#include "mesh/spatial_edge_difference.hpp"
#include "models/evaluate.hpp"
#include "models/model_config.hpp"

namespace fs = std::filesystem;

namespace mg::eval {

namespace {

nlohmann::json summary(const std::vector<double>& v) {
  return {{"mean", mesh::mean_of(v)}, {"median", mesh::median_of(v)}, {"values", v}};
}

// E_id / E_exp (paper eq. 9) over groups of mesh indices into `parts`.
nlohmann::json spread(const std::vector<mesh::Vertices>& parts, const std::vector<std::vector<int>>& groups,
                      const std::vector<std::string>& names) {
  std::vector<std::vector<mesh::Vertices>> g;
  for (auto& idx : groups) {
    g.emplace_back();
    for (int i : idx) g.back().push_back(parts[size_t(i)]);
  }
  const mesh::GroupSpread s = mesh::decomposition_error(g);
  nlohmann::json j = summary(s.per_group);
  j["groups"] = names;
  return j;
}

}  // namespace

nlohmann::json method_metrics(const MethodOutputs& m, const data::PreparedData& prep) {
  const auto& tm = prep.test_meshes();
  if (m.full.size() != tm.size()) throw Error(msg("eval: ", m.label, ": ", m.full.size(), " reconstructions for ", tm.size(), " test meshes"));
  std::vector<double> avd, sed;
  for (size_t t = 0; t < tm.size(); ++t) {
    const mesh::Vertices orig = centred(prep.mesh(tm[t]));
    avd.push_back(mesh::average_vertex_distance(orig, m.full[t]));                        // E_avd, mm
    sed.push_back(mesh::spatial_edge_difference(orig, m.full[t], prep.faces()).mean);   // E_sed, eq. (8)
  }
  nlohmann::json j = {{"label", m.label}, {"kind", m.kind}, {"source", m.source}, {"config", m.config},
                      {"E_avd", summary(avd)}, {"E_sed", summary(sed)}};
  if (!m.decomposes) {
    j["E_id"] = nullptr;
    j["E_exp"] = nullptr;
    return j;
  }
  // Groups: E_id per test identity over its expressions; E_exp per expression over test identities.
  std::map<int, std::vector<int>> by_id, by_exp;
  for (size_t t = 0; t < tm.size(); ++t) {
    by_id[prep.mesh_identity(tm[t])].push_back(int(t));
    by_exp[prep.mesh_expression(tm[t])].push_back(int(t));
  }
  std::vector<std::vector<int>> gi, ge;
  std::vector<std::string> ni, ne;
  for (auto& [id, v] : by_id) gi.push_back(v), ni.push_back(prep.identity_names()[size_t(id)]);
  for (auto& [e, v] : by_exp) ge.push_back(v), ne.push_back(prep.expression_names()[size_t(e)]);
  j["E_id"] = spread(m.identity, gi, ni);
  j["E_exp"] = spread(m.expression, ge, ne);
  return j;
}

nlohmann::json data_description(const data::PreparedData& prep) {
  std::vector<std::string> train, test;
  for (int i : prep.train_identities()) train.push_back(prep.identity_names()[size_t(i)]);
  for (int i : prep.test_identities()) test.push_back(prep.identity_names()[size_t(i)]);
  return {{"prep", fs::absolute(prep.dir()).lexically_normal().string()},
          {"layout", prep.layout()},
          {"identities", prep.identities()},
          {"expressions", prep.expressions()},
          {"meshes", prep.meshes()},
          {"train_identities", train},
          {"test_identities", test},
          {"train_meshes", prep.train_meshes().size()},
          {"test_meshes", prep.test_meshes().size()},
          {"augmented_identities", prep.augmented()},
          {"vertices", prep.vertices()},
          {"faces", prep.faces().rows()},
          {"units", "mm (E_avd, E_id, E_exp); E_sed is relative (dimensionless)"},
          {"alignment", "every mesh minus its own vertex centroid; no rotation or scale fitted"}};
}

namespace {

// Loss curves of a run: per stage, the train L_total and validation objective per epoch.
nlohmann::json training_curves(const std::string& run) {
  nlohmann::json out = nlohmann::json::object();
  const model::Config c = model::load_config(run + "/config.json");
  for (const auto& stage : model::stage_names(c.model)) {
    std::ifstream in(run + "/" + stage + "/log.jsonl");
    if (!in) continue;
    std::vector<double> tr, va;
    std::string line;
    while (std::getline(in, line)) {
      auto j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded()) throw Error(msg(run, "/", stage, "/log.jsonl: a line is not JSON"));
      tr.push_back(j.value("train", nlohmann::json::object()).value("L_total", 0.0));
      va.push_back(j.value("val", nlohmann::json::object()).value("objective", 0.0));
    }
    out[stage] = {{"train_L_total", tr}, {"val_objective", va}};
  }
  return out;
}

nlohmann::json read_back(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return nlohmann::json::parse(ss.str());
}

}  // namespace

nlohmann::json run_eval(const EvalOptions& opt) {
  if (opt.runs.empty()) throw UsageError("eval: at least one --run is required");
  for (auto& b : opt.baselines)
    if (b != "bilinear" && b != "linear")
      throw UsageError(msg("eval: --baselines: unknown baseline '", b, "' (expected bilinear, linear)"));
  std::vector<std::string> labels;
  for (auto& r : opt.runs) labels.push_back(run_label(r));  // validates every run before any work
  const std::string prep_dir = opt.prep.empty() ? recorded_prep(opt.runs[0]) : opt.prep;
  const std::string out = opt.out.empty() ? opt.runs[0] + "/eval" : opt.out;
  const data::PreparedData prep = data::PreparedData::open(prep_dir);
  fs::create_directories(out);

  Progress progress("eval", opt.quiet);
  std::vector<MethodOutputs> methods;
  for (size_t i = 0; i < opt.runs.size(); ++i) {
    progress.update(double(i) / double(opt.runs.size() + opt.baselines.size()), msg("run ", opt.runs[i]));
    methods.push_back(network_outputs(opt.runs[i], prep));
  }
  // Baselines get the first run's latent sizes (Table 1: 50 / 25 for all methods).
  const model::Config c0 = model::load_config(opt.runs[0] + "/config.json");
  const int rid = c0.model.variant == model::Variant::MeshAE ? 50 : c0.model.latent_id;
  const int rexp = c0.model.variant == model::Variant::MeshAE ? 25 : c0.model.latent_exp;
  for (auto& b : opt.baselines) {
    progress.update(double(methods.size()) / double(opt.runs.size() + opt.baselines.size()), msg("baseline ", b));
    methods.push_back(b == "bilinear" ? bilinear_outputs(prep, rid, rexp) : linear_outputs(prep, rid, rexp));
  }
  // Two runs with one configuration get their directory names appended, so rows stay distinct.
  std::map<std::string, int> seen;
  for (auto& m : methods) seen[m.label]++;
  for (auto& m : methods)
    if (seen[m.label] > 1 && m.kind == "network") m.label += " (" + fs::path(m.source).filename().string() + ")";

  nlohmann::json metrics = {{"data", data_description(prep)}, {"methods", nlohmann::json::array()}};
  for (auto& m : methods) metrics["methods"].push_back(method_metrics(m, prep));
  metrics["flame"] = "FLAME (Li et al. 2017) is not evaluated: its model is licence-gated and not available here.";
  nlohmann::json runs = nlohmann::json::array();
  for (size_t i = 0; i < opt.runs.size(); ++i)
    runs.push_back({{"run", opt.runs[i]}, {"label", methods[i].label}, {"curves", training_curves(opt.runs[i])}});
  metrics["runs"] = runs;
  progress.update(0.9, "figures");
  metrics["figures"] = write_figures(methods, prep, opt.runs, out, opt.figure_meshes);
  write_file_atomic(out + "/metrics.json", metrics.dump(2) + "\n");
  // The report is rendered from the file just written, never from the in-memory numbers.
  write_file_atomic(out + "/report.md", render_report(read_back(out + "/metrics.json")));
  progress.finish_line(msg("report at ", out, "/report.md"));
  return metrics;
}

}  // namespace mg::eval
