// report.md from metrics.json: every number printed here is read from the parsed file.
#include <cstdio>
#include <sstream>

#include "autograd/base/error.hpp"
#include "models/eval/evaluate.hpp"
#include "models/eval/evaluate_report.hpp"

namespace mg::eval {

namespace {

using json = nlohmann::json;
using namespace report;

std::string list(const json& a) {
  std::string s;
  for (auto& x : a) s += (s.empty() ? "" : ", ") + x.get<std::string>();
  return s;
}

std::string config_line(const json& m) {
  const json& c = m.at("config");
  std::ostringstream o;
  if (m.at("kind") == "pca") {
    o << "whole-face rank " << c.at("rank").get<int>() << ", requested " << c.at("requested_rank").get<int>();
    if (c.contains("requested_from")) o << " (" << c.at("requested_from").get<std::string>() << ")";
    o << ", clamped to the " << c.at("meshes").get<int>() << " training meshes - 1; no identity / expression split";
    return o.str();
  }
  if (m.at("kind") != "network") {
    o << "ranks " << c.at("rank_id").get<int>() << " (identity) x " << c.at("rank_exp").get<int>()
      << " (expression), requested " << c.at("requested_rank_id").get<int>() << " x "
      << c.at("requested_rank_exp").get<int>() << ", clamped to the training data";
    return o.str();
  }
  const json& md = c.at("model");
  o << "variant " << md.at("variant").get<std::string>() << ", features " << md.at("features").get<std::string>()
    << ", fusion " << (md.at("fusion").get<bool>() ? "on" : "off");
  if (md.at("variant") != "disentangled") o << ", latent " << md.at("latent_ae").get<int>();
  else o << ", z_id " << md.at("latent_id").get<int>() << ", z_exp " << md.at("latent_exp").get<int>();
  if (md.at("variant") == "coma")
    o << ", COMA filters " << md.at("coma_filters").dump() << " with down-sampling by "
      << md.at("sampling_factor").get<int>() << " after each";
  o << ", Chebyshev K " << md.at("cheb_order").get<int>() << "; epochs per stage:";
  for (auto& [name, s] : c.at("train").at("stages").items())
    o << " " << name << " " << s.at("epochs").get<int>() << " (" << s.value("optimizer", "adam") << ", lr "
      << num(s.at("lr")) << ", batch " << s.at("batch").get<int>() << ")";
  return o.str();
}

// Which identities the tables are about, and on which data.
void introduction(std::ostream& r, const json& d) {
  r << "# meshgrad evaluation\n\n";
  if (d.value("evaluated_on", "test identities") == "training identities")
    r << "**Evaluated on the training identities** (`eval --identities train`): the identities the network "
         "and the baselines were fitted to, a diagnostic of fit, not of generalisation. Below, \"test meshes\" "
         "and \"test identities\" are these.\n\n";
  const json held = d.value("test_expressions", json::array());
  if (!held.empty())  // an expression split: every identity trains, the held-out sequences are tested
    r << "Held-out expressions " << held.dump() << " of `" << d.at("prep").get<std::string>() << "` ("
      << d.at("layout").get<std::string>() << " layout; every identity trains on its other expressions): "
      << d.at("test_meshes").get<int>() << " test meshes of " << d.at("test_identities").size() << " identities, "
      << d.at("vertices").get<int>() << " vertices. All methods use the same split.\n\n";
  else
    r << "Test identities of `" << d.at("prep").get<std::string>() << "` (" << d.at("layout").get<std::string>()
      << " layout): " << d.at("test_meshes").get<int>() << " test meshes of " << d.at("test_identities").size()
      << " identities, " << d.at("vertices").get<int>() << " vertices. All methods use the same split.\n\n";
}

void transfer_section(std::ostream& r, const json& transfer) {
  if (transfer.empty()) return;
  r << "## Expression transfer (paper §5.1)\n\n| Method | Source | Target | E_avd to ground truth (mm) |\n|---|---|---|---|\n";
  for (auto& t : transfer)
    r << "| " << t.at("method").get<std::string>() << " | " << t.at("source").get<std::string>() << " | "
      << t.at("target").get<std::string>() << " | " << num(t.at("E_avd")) << " |\n";
  r << "\nGround truth: the synthetic data holds every expression on every identity.\n\n";
}

// One line per method; a network trained for fewer epochs than ours says that its row is not like for like.
void configuration_section(std::ostream& r, const json& methods) {
  r << "## Configuration\n\n";
  auto epochs = [](const json& m) {
    int n = 0;
    for (auto& [name, s] : m.at("config").at("train").at("stages").items()) n += s.at("epochs").get<int>();
    return n;
  };
  const json& ours = methods.at(0);
  for (auto& m : methods) {
    r << "- **" << m.at("label").get<std::string>() << "** (`" << m.at("source").get<std::string>()
      << "`): " << config_line(m);
    if (m.at("kind") == "network" && ours.at("kind") == "network" && epochs(m) < epochs(ours))
      r << " — trained with fewer epochs (" << epochs(m) << ") than " << ours.at("label").get<std::string>() << " ("
        << epochs(ours) << "), so its row is not a like-for-like comparison";
    // The paper gives MeshAE the latent of both our codes (75 = z_id 50 + z_exp 25, §4.3.1).
    const json& md = m.at("config").contains("model") ? m.at("config").at("model") : json::object();
    if (md.value("variant", "") == "coma" && ours.at("kind") == "network" &&
        ours.at("config").at("model").at("variant") == "disentangled") {
      const json& om = ours.at("config").at("model");
      const int sum = om.at("latent_id").get<int>() + om.at("latent_exp").get<int>();
      r << " — its latent " << md.at("latent_ae").get<int>()
        << (md.at("latent_ae").get<int>() == sum ? " equals " : " differs from ") << ours.at("label").get<std::string>()
        << "'s z_id + z_exp = " << sum << ", as the paper's MeshAE has 75 = 50 + 25";
    }
    r << "\n";
  }
}

void data_section(std::ostream& r, const json& d) {
  r << "\n## Data\n\n";
  r << "- prepared data: `" << d.at("prep").get<std::string>() << "`, layout " << d.at("layout").get<std::string>()
    << "\n";
  r << "- " << d.at("identities").get<int>() << " identities x " << d.at("expressions").get<int>() << " expressions, "
    << d.at("meshes").get<int>() << " meshes; " << d.at("augmented_identities").get<int>() << " augmented identities\n";
  r << "- training identities (" << d.at("train_identities").size() << "): " << list(d.at("train_identities")) << "\n";
  r << "- test identities (" << d.at("test_identities").size() << "): " << list(d.at("test_identities")) << "\n";
  r << "- " << d.at("vertices").get<int>() << " vertices, " << d.at("faces").get<int>()
    << " faces; units: " << d.at("units").get<std::string>() << "\n";
  r << "- alignment: " << d.at("alignment").get<std::string>() << "\n\n";
}

void curves_section(std::ostream& r, const json& runs, const json& files) {
  r << "## Training curves\n\n";
  for (size_t i = 0; i < runs.size(); ++i) {
    const json& run = runs[i];
    const std::string key = "curves_" + std::to_string(i);
    r << "### " << run.at("label").get<std::string>() << " (`" << run.at("run").get<std::string>() << "`)\n\n";
    if (files.contains(key)) r << "![training curves](" << files.at(key).get<std::string>() << ")\n\n";
    else r << "No log.jsonl found in this run.\n\n";
  }
}

void figures_section(std::ostream& r, const json& files) {
  r << "## Figures\n\n";
  const std::pair<const char*, const char*> figs[] = {
      {"decomposition", "Decomposition (paper Fig. 3): input, identity mesh, expression mesh"},
      {"interpolation", "Latent interpolation in steps of 0.25 (paper Fig. 4)"},
      {"transfer", "Expression transfer, ours vs bilinear vs ground truth, per-vertex error (paper Fig. 5)"},
      {"reconstruction_error", "Per-vertex reconstruction error of every method"}};
  for (auto& [key, title] : figs)
    if (files.contains(key))
      r << "### " << title << "\n\n![" << key << "](" << files.at(key).get<std::string>() << ")\n\n";
}

}  // namespace

std::string render_report(const json& metrics) {
  std::ostringstream r;
  const json& files = metrics.at("figures").at("files");
  introduction(r, metrics.at("data"));
  table1(r, metrics, "authors");
  table1(r, metrics, "centroid");
  per_identity_table(r, metrics);
  parts_table(r, metrics);
  r << "FLAME: " << metrics.at("flame").get<std::string>() << "\n\n";
  baseline_section(r, metrics);
  linearity_section(r, metrics);
  verdict(r, metrics);
  transfer_section(r, metrics.at("figures").at("transfer"));
  configuration_section(r, metrics.at("methods"));
  data_section(r, metrics.at("data"));
  curves_section(r, metrics.at("runs"), files);
  figures_section(r, files);
  return r.str();
}

}  // namespace mg::eval
