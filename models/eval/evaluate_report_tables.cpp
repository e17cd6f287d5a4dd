// report.md's tables: Table 1 under both protocols, per identity, baseline ranks, linearity
// diagnostic, and the decomposition verdict. Every number is read from metrics.json.
#include <cstdio>

#include "models/eval/evaluate_report.hpp"

namespace mg::eval::report {

using json = nlohmann::json;

std::string num(const json& v) {
  if (!v.is_number()) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v.get<double>());
  return b;
}

const json* find_kind(const json& methods, const std::string& kind) {
  for (auto& m : methods)
    if (m.at("kind") == kind) return &m;
  return nullptr;
}

namespace {

const char* kMetrics[] = {"E_avd", "E_sed", "E_id", "E_exp"};

std::string interval(const json& metric) {
  return "[" + num(metric.at("ci95")[0]) + ", " + num(metric.at("ci95")[1]) + "]";
}

std::string cells(const json& metric) {
  if (metric.is_null()) return " - | - | - |";
  return " " + num(metric.at("mean")) + " | " + num(metric.at("median")) + " | " + interval(metric) + " |";
}

bool overlap(const json& a, const json& b) {
  return a.at("ci95")[0].get<double>() <= b.at("ci95")[1].get<double>() &&
         b.at("ci95")[0].get<double>() <= a.at("ci95")[1].get<double>();
}

}  // namespace

void table1(std::ostream& r, const json& metrics, const std::string& protocol) {
  const json& p = metrics.at("protocols");
  const bool authors = protocol == "authors";
  const bool front = authors && !p.at("authors").at("front_face").is_null();
  if (authors)
    r << "## Table 1 (authors' protocol: Kabsch over the " << (front ? "front face" : "whole face, no front-face mask")
      << "; paper §4.2)\n\n";
  else r << "## Table 1 (centroid protocol: centroids removed, all vertices)\n\n";
  r << "| Method |";
  for (const char* k : kMetrics) r << " " << k << " mean | " << k << " median | " << k << " 95% CI |";
  r << "\n|---|";
  for (int c = 0; c < 12; ++c) r << "---|";
  r << "\n";
  for (auto& m : metrics.at("methods")) {
    const json& x = m.at(protocol);
    r << "| " << m.at("label").get<std::string>() << " |";
    for (const char* k : kMetrics) r << cells(x.at(k));
    r << "\n";
  }
  // FLAME itself is licence-gated: its row says n/a unless the FLAME-style model stands in for it.
  bool flame_style = false;
  for (auto& m : metrics.at("methods")) flame_style = flame_style || m.at("kind") == "flame";
  if (!flame_style) {
    r << "| FLAME |";
    for (int c = 0; c < 12; ++c) r << " n/a |";
    r << "\n";
  }
  r << "\n";
  const json& d = p.at(protocol);
  r << "- E_avd: " << d.at("E_avd").get<std::string>() << "\n- E_sed: " << d.at("E_sed").get<std::string>()
    << "\n- E_id / E_exp: " << d.at("E_id_E_exp").get<std::string>() << "\n\n";
  if (authors) {
    const json& b = p.at("bootstrap");
    r << "E_avd, E_id and E_exp in mm; E_sed is relative (dimensionless, paper eq. 7-8). Mean and median over the test "
         "meshes (E_avd, E_sed), the test identities (E_id) and the expressions (E_exp). 95% CI: percentile bootstrap "
         "interval of the mean, "
      << b.at("resamples").get<int>()
      << " resamples of the test identities with "
         "replacement (seed "
      << b.at("seed").get<uint64_t>() << "; " << b.at("statistics").get<std::string>()
      << "). \"-\": the method has no identity/expression decomposition (MeshAE, as in the paper; PCA).\n\n";
  }
}

void per_identity_table(std::ostream& r, const json& metrics) {
  const json& ids = metrics.at("data").at("test_identities");
  r << "### Per test identity (authors' protocol, mm)\n\n| Method | metric |";
  for (auto& n : ids) r << " " << n.get<std::string>() << " |";
  r << "\n|---|---|";
  for (size_t i = 0; i < ids.size(); ++i) r << "---|";
  r << "\n";
  for (auto& m : metrics.at("methods")) {
    const json& x = m.at("authors");
    r << "| " << m.at("label").get<std::string>() << " | E_avd |";
    for (auto& v : x.at("E_avd").at("per_identity")) r << " " << num(v) << " |";
    r << "\n";
    if (x.at("E_id").is_null()) continue;
    r << "| " << m.at("label").get<std::string>() << " | E_id |";
    for (auto& v : x.at("E_id").at("values")) r << " " << num(v) << " |";
    r << "\n";
  }
  r << "\nE_avd of an identity: the mean over its test meshes; E_id: its spread (paper eq. 9).\n\n";
}

void parts_table(std::ostream& r, const json& metrics) {
  r << "### Accuracy of the parts (authors' protocol, mm)\n\n"
       "E_avd of each test mesh's identity mesh against its identity's true neutral (M_id), and of its expression "
       "mesh against the true expression on the mean face (M_exp), aligned and measured like E_avd above. Not a "
       "paper metric: it says which part a reconstruction error comes from.\n\n"
       "| Method | identity mesh mean | 95% CI | expression mesh mean | 95% CI | whole face (E_avd) |\n|---|---|---|---|---|---|\n";
  for (auto& m : metrics.at("methods")) {
    const json& x = m.at("authors");
    if (!x.contains("E_avd_identity")) continue;
    r << "| " << m.at("label").get<std::string>() << " | " << num(x.at("E_avd_identity").at("mean")) << " | "
      << interval(x.at("E_avd_identity")) << " | " << num(x.at("E_avd_expression").at("mean")) << " | "
      << interval(x.at("E_avd_expression")) << " | " << num(x.at("E_avd").at("mean")) << " |\n";
  }
  r << "\n";
}

void baseline_section(std::ostream& r, const json& metrics) {
  if (!metrics.contains("baselines")) return;
  const json& b = metrics.at("baselines");
  r << "## Baselines' ranks and data\n\n";
  r << "Fitted on the " << b.at("identities").size() << " identities the network trains on ("
    << b.at("rule").get<std::string>() << ", validation fraction " << num(b.at("validation_fraction")) << "), all "
    << metrics.at("data").at("expressions").get<int>() << " expressions; requested ranks = the first run's "
    << "latent sizes (" << b.at("requested_rank_id").get<int>() << " x " << b.at("requested_rank_exp").get<int>()
    << ").\n\n";
  bool header = false;
  for (auto& m : metrics.at("methods")) {
    if (m.at("kind") == "network" || m.at("kind") == "pca") continue;
    if (!header)
      r << "| Baseline | identity rank | expression rank | requested | clamped to |\n|---|---|---|---|---|\n";
    header = true;
    const json& c = m.at("config");
    r << "| " << m.at("label").get<std::string>() << " | " << c.at("rank_id").get<int>() << " | "
      << c.at("rank_exp").get<int>() << " | " << c.at("requested_rank_id").get<int>() << " x "
      << c.at("requested_rank_exp").get<int>() << " | " << c.at("identities").get<int>() << " identities x "
      << c.at("expressions").get<int>() << " expressions |\n";
  }
  if (header) r << "\n";
  // PCA has one whole-face rank, chosen by its own rule (docs/baselines.md, "PCA"): a line, not a table row.
  for (auto& m : metrics.at("methods")) {
    if (m.at("kind") != "pca") continue;
    const json& c = m.at("config");
    r << "- " << m.at("label").get<std::string>() << ": whole-face rank " << c.at("rank").get<int>() << ", requested "
      << c.at("requested_rank").get<int>();
    if (c.contains("requested_from")) r << " (" << c.at("requested_from").get<std::string>() << ")";
    r << ", at most " << c.at("meshes").get<int>() - 1 << " for the " << c.at("meshes").get<int>()
      << " training meshes (" << c.at("identities").get<int>() << " identities x " << c.at("expressions").get<int>()
      << " expressions); no identity / expression split, so E_id and E_exp are \"-\".\n\n";
  }
}

void linearity_section(std::ostream& r, const json& metrics) {
  if (!metrics.contains("linearity") || metrics.at("linearity").is_null()) return;
  const json& l = metrics.at("linearity");
  r << "## Linearity diagnostic\n\nRelative residual " << l.at("residual").get<std::string>() << ".\n\n";
  r << "| Fit | ranks (requested) | training residual | test residual |\n|---|---|---|---|\n";
  for (auto& f : l.at("fits")) {
    r << "| " << f.at("fit").get<std::string>() << " | ";
    if (f.at("rank_id").is_null()) r << "-";
    else
      r << f.at("rank_id").get<int>() << " x " << f.at("rank_exp").get<int>() << " ("
        << f.at("requested_rank_id").get<int>() << " x " << f.at("requested_rank_exp").get<int>() << ")";
    r << " | " << num(f.at("train")) << " | " << num(f.at("test")) << " |\n";
  }
  r << "\n- training (" << l.at("train_meshes").get<int>() << " meshes): " << l.at("train").get<std::string>()
    << "\n- test (" << l.at("test_meshes").get<int>() << " meshes): " << l.at("test").get<std::string>() << "\n\n";
}

void verdict(std::ostream& r, const json& metrics) {
  const json& methods = metrics.at("methods");
  const json& ours = methods.at(0);
  const json* bil = find_kind(methods, "bilinear");
  const std::string me = ours.at("label").get<std::string>();
  r << "## Decomposition against the bilinear model (authors' protocol)\n\n";
  if (!bil) {
    r << "The bilinear baseline was not run (`--baselines bilinear`), so the paper's central comparison is not made.\n\n";
    return;
  }
  for (const char* key : {"E_id", "E_exp", "E_avd"}) {
    const json &a = ours.at("authors").at(key), &b = bil->at("authors").at(key);
    if (a.is_null()) {
      r << "- " << key << ": " << me << " has no decomposition, so it cannot be compared.\n";
      continue;
    }
    const bool lower = a.at("mean").get<double>() < b.at("mean").get<double>();
    r << "- " << key << ": " << me << " " << num(a.at("mean")) << " " << interval(a) << " vs bilinear "
      << num(b.at("mean")) << " " << interval(b) << " — "
      << (lower ? "ours is lower, as the paper claims" : "**ours is NOT lower than the bilinear baseline's**")
      << (overlap(a, b) ? "; the 95% intervals overlap, so these test identities do not separate the two."
                        : "; the 95% intervals do not overlap.")
      << "\n";
  }
  r << "\nNothing is tuned on the test identities (training selects checkpoints on held-out training identities only).\n\n";
}

}  // namespace mg::eval::report
