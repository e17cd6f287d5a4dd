// Table 2 of the paper (§4.4): folds of an expression split, pooled (models/eval/crossval.hpp).
#include "models/eval/crossval.hpp"

#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/json_file.hpp"
#include "mesh/metrics.hpp"
#include "mesh/render/plot.hpp"
#include "mesh/render/png.hpp"
#include "models/data/loader.hpp"
#include "models/eval/evaluate_report.hpp"

namespace fs = std::filesystem;

namespace mg::eval {

namespace {

using json = nlohmann::json;

// One fold as eval measured it: its held-out sequence, the subject of each test mesh and each
// method's per-mesh values (test-mesh order).
struct Fold {
  std::string dir, expression;
  std::vector<std::string> subjects;
  std::vector<std::string> labels;  // method order of metrics.json
  std::map<std::string, json> methods;
};

Fold read_fold(const std::string& dir, const std::string& protocol) {
  Fold f;
  f.dir = dir;
  const std::string path = dir + "/metrics.json";
  if (!fs::is_regular_file(path))
    throw Error(msg(dir, ": no metrics.json (a fold is the --out folder of meshgrad eval)"));
  const json m = read_json_file(path, "meshgrad eval's metrics");
  const json& data = m.at("data");
  const std::vector<std::string> held = data.value("test_expressions", std::vector<std::string>{});
  if (held.size() != 1)
    throw Error(msg(path, ": data.test_expressions is ", json(held).dump(),
                    "; a fold holds out one sequence (prepare --test-expressions SEQ)"));
  f.expression = held[0];
  const data::PreparedData prep = data::PreparedData::open(data.at("prep").get<std::string>());
  if (prep.test_meshes().empty()) throw Error(msg(path, ": the fold has no test meshes (", prep.dir(), ")"));
  for (int k : prep.test_meshes()) f.subjects.push_back(prep.identity_names()[size_t(prep.mesh_identity(k))]);
  for (const json& method : m.at("methods")) {
    const std::string label = method.at("label");
    const json& e = method.at(protocol).at("E_avd");
    if (e.at("values").size() != f.subjects.size())
      throw Error(msg(path, ": method '", label, "' has ", e.at("values").size(), " E_avd values for ",
                      f.subjects.size(), " test meshes"));
    f.labels.push_back(label);
    f.methods[label] = e;
  }
  return f;
}

// Median over the meshes of the drawn subjects (each counted once per draw of its subject).
Interval grouped_median_interval(const std::vector<double>& values, const std::vector<int>& owner,
                                 const std::vector<std::vector<int>>& draws, double level) {
  std::vector<std::vector<double>> by_owner(draws.at(0).size());
  for (size_t k = 0; k < values.size(); ++k) by_owner[size_t(owner[k])].push_back(values[k]);
  std::vector<double> stats;
  stats.reserve(draws.size());
  for (const auto& d : draws) {
    std::vector<double> drawn;
    for (int s : d) drawn.insert(drawn.end(), by_owner[size_t(s)].begin(), by_owner[size_t(s)].end());
    stats.push_back(mesh::median_of(std::move(drawn)));
  }
  return percentile_interval(std::move(stats), level);
}

std::string fold_figure(const std::vector<Fold>& folds, const std::vector<std::string>& labels,
                        const std::string& out) {
  static const mesh::Rgb colours[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},
                                      {214, 39, 40},  {148, 103, 189}, {140, 86, 75}};
  std::vector<plot::Series> series;
  for (size_t i = 0; i < labels.size(); ++i) {
    // The legend shares the top row with the title: the label without its parenthesised details.
    plot::Series s{labels[i].substr(0, labels[i].find(" (")), {}, colours[i % 6]};
    for (const Fold& f : folds) s.y.push_back(f.methods.at(labels[i]).at("mean").get<double>());
    series.push_back(std::move(s));
  }
  plot::PlotOptions po;
  po.width = 720;
  po.height = 360;
  po.title = "Table 2 per fold (mm)";
  po.x_label = "fold (held-out sequence, in table2.md's order)";
  po.log_y = false;
  mesh::write_png(out + "/table2_folds.png", plot::line_plot(series, po));
  return "table2_folds.png";
}

std::string markdown(const json& t, const std::vector<std::string>& labels) {
  using report::num;
  std::ostringstream r;
  r << "# Table 2: expression extrapolation (" << t.at("folds").size() << "-fold cross-validation over sequences)\n\n"
    << "Each fold trains on every subject's other sequences and tests on the held-out one (paper §4.4). Mean and "
       "median over the test meshes of each mesh's mean vertex distance (mm, "
    << t.at("protocol").get<std::string>()
    << " protocol); 95 % intervals by resampling subjects (docs/evaluation.md, \"Table 2\").\n\n"
    << "| method | mean (mm) | 95 % CI | median (mm) | 95 % CI |\n|---|---|---|---|---|\n";
  for (const std::string& l : labels) {
    const json& p = t.at("pooled").at(l);
    r << "| " << l << " | " << num(p.at("mean")) << " | [" << num(p.at("ci95_mean")[0]) << ", "
      << num(p.at("ci95_mean")[1]) << "] | " << num(p.at("median")) << " | [" << num(p.at("ci95_median")[0]) << ", "
      << num(p.at("ci95_median")[1]) << "] |\n";
  }
  r << "\nThe paper's Table 2 (real COMA data, full resolution): FLAME 2.001 / 1.615 mm, ours 1.643 / 1.536 mm "
       "(mean / median).\n\n## Per fold (mean / median, mm)\n\n| held-out sequence | test meshes |";
  for (const std::string& l : labels) r << " " << l << " |";
  r << "\n|---|---|";
  for (size_t i = 0; i < labels.size(); ++i) r << "---|";
  r << "\n";
  for (const json& f : t.at("folds")) {
    r << "| " << f.at("expression").get<std::string>() << " | " << f.at("test_meshes") << " |";
    for (const std::string& l : labels)
      r << " " << num(f.at("methods").at(l).at("mean")) << " / " << num(f.at("methods").at(l).at("median")) << " |";
    r << "\n";
  }
  r << "\n![per fold](" << t.at("figure").get<std::string>() << ")\n";
  return r.str();
}

}  // namespace

json run_crossval(const CrossvalOptions& o) {
  if (o.folds.empty()) throw UsageError("crossval: give at least one fold (--fold DIR)");
  if (o.out.empty()) throw UsageError("crossval: --out DIR is required");
  if (o.protocol != "centroid" && o.protocol != "authors")
    throw UsageError(msg("crossval: --protocol must be centroid or authors, got '", printable(o.protocol), "'"));
  std::vector<Fold> folds;
  std::set<std::string> held;
  for (const std::string& d : o.folds) {
    folds.push_back(read_fold(d, o.protocol));
    const Fold& f = folds.back();
    if (!held.insert(f.expression).second)
      throw Error(msg(d, ": holds out '", f.expression, "', as an earlier fold does; each fold holds out its own"));
    if (f.labels != folds[0].labels)
      throw Error(msg(d, ": methods ", json(f.labels).dump(), " differ from ", folds[0].dir, "'s ",
                      json(folds[0].labels).dump(), " (evaluate every fold with the same runs and baselines)"));
  }
  const std::vector<std::string>& labels = folds[0].labels;
  // Subjects pooled by name; every fold tests every subject, so the slots are the same for all.
  std::map<std::string, int> slot;
  for (const Fold& f : folds)
    for (const std::string& s : f.subjects) slot.emplace(s, int(slot.size()));
  std::vector<int> owner;
  for (const Fold& f : folds)
    for (const std::string& s : f.subjects) owner.push_back(slot.at(s));
  const auto draws = bootstrap_draws(int(slot.size()), o.bootstrap);

  json t = {{"protocol", o.protocol},
            {"statistic", "per test mesh, its mean vertex distance (mm); mean and median over the meshes"},
            {"bootstrap",
             {{"resamples", o.bootstrap.resamples},
              {"seed", o.bootstrap.seed},
              {"level", o.bootstrap.level},
              {"unit", "subjects, with all their test meshes of every fold"}}},
            {"subjects", slot.size()},
            {"paper", {{"FLAME", {{"mean", 2.001}, {"median", 1.615}}}, {"Ours", {{"mean", 1.643}, {"median", 1.536}}}}},
            {"folds", json::array()},
            {"pooled", json::object()}};
  for (const Fold& f : folds) {
    json methods = json::object();
    for (const std::string& l : labels) {
      const json& e = f.methods.at(l);
      methods[l] = {{"mean", e.at("mean")}, {"median", e.at("median")}, {"ci95", e.at("ci95")}};
    }
    t["folds"].push_back(
        {{"dir", f.dir}, {"expression", f.expression}, {"test_meshes", f.subjects.size()}, {"methods", methods}});
  }
  for (const std::string& l : labels) {
    std::vector<double> v;
    for (const Fold& f : folds)
      for (const json& x : f.methods.at(l).at("values")) v.push_back(x.get<double>());
    const Interval cm = grouped_mean_interval(v, owner, draws, o.bootstrap.level);
    const Interval cq = grouped_median_interval(v, owner, draws, o.bootstrap.level);
    t["pooled"][l] = {{"mean", mesh::mean_of(v)},
                      {"median", mesh::median_of(v)},
                      {"ci95_mean", {cm[0], cm[1]}},
                      {"ci95_median", {cq[0], cq[1]}},
                      {"meshes", v.size()}};
  }
  fs::create_directories(o.out);
  t["figure"] = fold_figure(folds, labels, o.out);
  write_file_atomic(o.out + "/table2.json", t.dump(2) + "\n");
  write_file_atomic(o.out + "/table2.md", markdown(t, labels));
  return t;
}

}  // namespace mg::eval
