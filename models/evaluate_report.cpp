// report.md from metrics.json: every number printed here is read from the parsed file.
#include <cstdio>
#include <sstream>

#include "autograd/error.hpp"
#include "models/evaluate.hpp"

namespace mg::eval {

namespace {

using json = nlohmann::json;

std::string num(const json& v) {
  if (!v.is_number()) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v.get<double>());
  return b;
}

std::string cells(const json& metric) {
  if (metric.is_null()) return " - | - |";
  return " " + num(metric.at("mean")) + " | " + num(metric.at("median")) + " |";
}

const json* find_kind(const json& methods, const std::string& kind) {
  for (auto& m : methods)
    if (m.at("kind") == kind) return &m;
  return nullptr;
}

std::string list(const json& a) {
  std::string s;
  for (auto& x : a) s += (s.empty() ? "" : ", ") + x.get<std::string>();
  return s;
}

std::string config_line(const json& m) {
  const json& c = m.at("config");
  std::ostringstream o;
  if (m.at("kind") != "network") {
    o << "ranks " << c.at("rank_id").get<int>() << " (identity) x " << c.at("rank_exp").get<int>()
      << " (expression), requested " << c.at("requested_rank_id").get<int>() << " x "
      << c.at("requested_rank_exp").get<int>() << ", clamped to the training data";
    return o.str();
  }
  const json& md = c.at("model");
  o << "variant " << md.at("variant").get<std::string>() << ", features " << md.at("features").get<std::string>()
    << ", fusion " << (md.at("fusion").get<bool>() ? "on" : "off");
  if (md.at("variant") == "meshae") o << ", latent " << md.at("latent_ae").get<int>();
  else o << ", z_id " << md.at("latent_id").get<int>() << ", z_exp " << md.at("latent_exp").get<int>();
  o << ", Chebyshev K " << md.at("cheb_order").get<int>() << "; epochs per stage:";
  for (auto& [name, s] : c.at("train").at("stages").items())
    o << " " << name << " " << s.at("epochs").get<int>() << " (lr " << num(s.at("lr")) << ", batch "
      << s.at("batch").get<int>() << ")";
  return o.str();
}

}  // namespace

std::string render_report(const json& metrics) {
  std::ostringstream r;
  const json& d = metrics.at("data");
  const json& methods = metrics.at("methods");
  const json& files = metrics.at("figures").at("files");
  r << "# meshgrad evaluation\n\n";
  r << "Test identities of `" << d.at("prep").get<std::string>() << "` (" << d.at("layout").get<std::string>()
    << " layout): " << d.at("test_meshes").get<int>() << " test meshes of " << d.at("test_identities").size()
    << " identities, " << d.at("vertices").get<int>() << " vertices. All methods use the same split.\n\n";

  r << "## Table 1\n\n";
  r << "| Method | E_avd mean | E_avd median | E_sed mean | E_sed median | E_id mean | E_id median | E_exp mean | E_exp median |\n";
  r << "|---|---|---|---|---|---|---|---|---|\n";
  for (auto& m : methods)
    r << "| " << m.at("label").get<std::string>() << " |" << cells(m.at("E_avd")) << cells(m.at("E_sed"))
      << cells(m.at("E_id")) << cells(m.at("E_exp")) << "\n";
  r << "| FLAME | n/a | n/a | n/a | n/a | n/a | n/a | n/a | n/a |\n\n";
  r << "E_avd, E_id and E_exp in mm; E_sed is relative (dimensionless, paper eq. 7-8). Mean and median over "
       "the test meshes (E_avd, E_sed), the test identities (E_id) and the expressions (E_exp). "
       "Every mesh is compared after removing its own centroid (no rotation or scale fitted). "
       "\"-\": the method has no identity/expression decomposition (MeshAE, as in the paper).\n\n";
  r << "FLAME: " << metrics.at("flame").get<std::string>() << "\n\n";

  // The paper's central claim, stated from the numbers above.
  const json& ours = methods.at(0);
  const json* bil = find_kind(methods, "bilinear");
  r << "## Decomposition against the bilinear model\n\n";
  if (!bil) {
    r << "The bilinear baseline was not run (`--baselines bilinear`), so the paper's central comparison is not made.\n\n";
  } else if (ours.at("E_id").is_null()) {
    r << ours.at("label").get<std::string>() << " has no decomposition, so E_id / E_exp cannot be compared.\n\n";
  } else {
    for (const char* key : {"E_id", "E_exp"}) {
      const double a = ours.at(key).at("mean").get<double>(), b = bil->at(key).at("mean").get<double>();
      r << "- " << key << ": " << ours.at("label").get<std::string>() << " " << num(ours.at(key).at("mean")) << " mm vs bilinear "
        << num(bil->at(key).at("mean")) << " mm — "
        << (a < b ? "ours is lower, as the paper claims."
                  : "**ours is NOT lower than the bilinear baseline's** on these test identities; the paper's claim "
                    "is not reproduced by this run.")
        << "\n";
    }
    r << "\nThe numbers are not tuned on the test identities (training selects checkpoints on held-out training identities only).\n\n";
  }

  const json& transfer = metrics.at("figures").at("transfer");
  if (!transfer.empty()) {
    r << "## Expression transfer (paper §5.1)\n\n| Method | Source | Target | E_avd to ground truth (mm) |\n|---|---|---|---|\n";
    for (auto& t : transfer)
      r << "| " << t.at("method").get<std::string>() << " | " << t.at("source").get<std::string>() << " | "
        << t.at("target").get<std::string>() << " | " << num(t.at("E_avd")) << " |\n";
    r << "\nGround truth: the synthetic data holds every expression on every identity.\n\n";
  }

  r << "## Configuration\n\n";
  auto epochs = [](const json& m) {
    int n = 0;
    for (auto& [name, s] : m.at("config").at("train").at("stages").items()) n += s.at("epochs").get<int>();
    return n;
  };
  for (auto& m : methods) {
    r << "- **" << m.at("label").get<std::string>() << "** (`" << m.at("source").get<std::string>() << "`): " << config_line(m);
    if (m.at("kind") == "network" && ours.at("kind") == "network" && epochs(m) < epochs(ours))
      r << " — trained with fewer epochs (" << epochs(m) << ") than " << ours.at("label").get<std::string>() << " ("
        << epochs(ours) << "), so its row is not a like-for-like comparison";
    r << "\n";
  }
  r << "\n## Data\n\n";
  r << "- prepared data: `" << d.at("prep").get<std::string>() << "`, layout " << d.at("layout").get<std::string>() << "\n";
  r << "- " << d.at("identities").get<int>() << " identities x " << d.at("expressions").get<int>() << " expressions, "
    << d.at("meshes").get<int>() << " meshes; " << d.at("augmented_identities").get<int>() << " augmented identities\n";
  r << "- training identities (" << d.at("train_identities").size() << "): " << list(d.at("train_identities")) << "\n";
  r << "- test identities (" << d.at("test_identities").size() << "): " << list(d.at("test_identities")) << "\n";
  r << "- " << d.at("vertices").get<int>() << " vertices, " << d.at("faces").get<int>() << " faces; units: "
    << d.at("units").get<std::string>() << "\n";
  r << "- alignment: " << d.at("alignment").get<std::string>() << "\n\n";

  r << "## Training curves\n\n";
  for (size_t i = 0; i < metrics.at("runs").size(); ++i) {
    const json& run = metrics.at("runs")[i];
    const std::string key = "curves_" + std::to_string(i);
    r << "### " << run.at("label").get<std::string>() << " (`" << run.at("run").get<std::string>() << "`)\n\n";
    if (files.contains(key)) r << "![training curves](" << files.at(key).get<std::string>() << ")\n\n";
    else r << "No log.jsonl found in this run.\n\n";
  }

  r << "## Figures\n\n";
  const std::pair<const char*, const char*> figs[] = {
      {"decomposition", "Decomposition (paper Fig. 3): input, identity mesh, expression mesh"},
      {"interpolation", "Latent interpolation in steps of 0.25 (paper Fig. 4)"},
      {"transfer", "Expression transfer, ours vs bilinear vs ground truth, per-vertex error (paper Fig. 5)"},
      {"reconstruction_error", "Per-vertex reconstruction error of every method"}};
  for (auto& [key, title] : figs)
    if (files.contains(key)) r << "### " << title << "\n\n![" << key << "](" << files.at(key).get<std::string>() << ")\n\n";
  return r.str();
}

}  // namespace mg::eval
