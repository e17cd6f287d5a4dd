// meshgrad eval: paper Table 1 (E_avd, E_sed, E_id, E_exp) for trained runs and baselines, plus the
// report with figures (models/eval/evaluate.hpp, docs/evaluation.md).
#include <cstdio>
#include <sstream>

#include "autograd/base/error.hpp"
#include "models/cli/args.hpp"
#include "models/cli/report_assets.hpp"
#include "models/eval/evaluate.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_eval {
namespace {

const char* kUsage =
    "usage: meshgrad eval --run RUN [--run RUN2 ...] [--prep PREP] [--baselines bilinear,linear,pca,flame]\n"
    "                     [--out DIR] [--figure-meshes N] [--fit-codes N]\n"
    "                     [--fit-loss features|vertices|both] [--fit-lr LR] [--fit-prior W]\n"
    "                     [--identities test|train] [--baseline-ranks ID,EXP]\n"
    "                     [--quiet]\n"
    "Evaluates every run (the first is the trained model, the others ablations, each labelled from its\n"
    "config) and the baselines (fitted on the identities the first run trains on, its latent sizes as\n"
    "ranks) on the test identities of PREP (default: the prep recorded in the first run), under the\n"
    "authors' protocol (Kabsch over PREP's front face) and the centroid protocol, with 95% bootstrap\n"
    "intervals. Writes DIR/metrics.json, DIR/report.md, the figures and DIR/report.html (the figures'\n"
    "meshes in 3D beside the tables; one file, open it in a browser) (default DIR: RUN/eval).\n"
    "--baselines takes a comma-separated list of bilinear, linear (the default is both) and pca: a\n"
    "whole-face PCA of every training mesh with as many components as the first autoencoder run's\n"
    "latent_ae, else the first run's latent_id + latent_exp (no identity / expression split, like\n"
    "the autoencoders); flame: a FLAME-style model (template, identity and expression blendshapes,\n"
    "skinning over root / neck / jaw with learnt weights) trained on the same identities with the\n"
    "same ranks, each test mesh fitted by Levenberg-Marquardt (docs/baselines.md); --baselines none\n"
    "skips them. --baseline-ranks ID,EXP gives the identity x\n"
    "expression baselines these ranks instead of the first run's latent sizes.\n"
    "--fit-codes N (1..10000) also evaluates the first run with each test mesh's codes refined by N\n"
    "Adam steps (learning rate --fit-lr, default 0.02) on its reconstruction, as ALS fits the bilinear\n"
    "weights to each mesh (a row of its own): on the training losses' L1 to the mesh's features\n"
    "(--fit-loss features, the default) or on the mean squared vertex distance of the decoded mesh\n"
    "(--fit-loss vertices, ALS's objective; both: a row each; docs/evaluation.md). --fit-prior W\n"
    "(default 0) adds W times the codes' mean squared distance from the encoder's to the fit's\n"
    "objective.\n"
    "--identities train evaluates on the identities the network trained on instead of the test ones\n"
    "(the baselines are fitted on the same): a diagnostic of fit against generalisation.\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  mg::eval::EvalOptions o;
  o.runs = a.get_all("--run");
  o.prep = a.get("--prep", "");
  const std::string b = a.get("--baselines", "bilinear,linear");
  o.out = a.get("--out", "");
  o.figure_meshes = a.get_int32("--figure-meshes", 4, 1, 16);
  o.fit_codes = a.get_int32("--fit-codes", 0, 0, 10000);
  const std::string fit_loss = a.get_choice("--fit-loss", "features", {"features", "vertices", "both"});
  o.fit_lr = a.get_double("--fit-lr", 0.02);
  o.fit_prior = a.get_double("--fit-prior", 0.0);
  o.on_training = a.get_choice("--identities", "test", {"test", "train"}) == "train";
  const std::string br = a.get("--baseline-ranks", "");
  o.quiet = a.flag("--quiet");
  o.html = mg::cli::report_assets();
  a.finish();
  if (o.runs.empty()) throw mg::UsageError("meshgrad eval: --run RUN is required");
  using mg::model::FitLoss;
  o.fit_losses = fit_loss == "both"       ? std::vector<FitLoss>{FitLoss::Features, FitLoss::Vertices}
                 : fit_loss == "vertices" ? std::vector<FitLoss>{FitLoss::Vertices}
                                          : std::vector<FitLoss>{FitLoss::Features};
  if (!(o.fit_lr > 0) || !(o.fit_lr <= 10)) throw mg::UsageError("meshgrad eval: --fit-lr must be in (0, 10]");
  if (!(o.fit_prior >= 0) || !(o.fit_prior <= 1e6))
    throw mg::UsageError("meshgrad eval: --fit-prior must be in [0, 1e6]");
  if (!br.empty()) {
    const auto comma = br.find(',');
    try {
      size_t n1 = 0, n2 = 0;
      o.baseline_rank_id = std::stoi(br.substr(0, comma), &n1);
      o.baseline_rank_exp = comma == std::string::npos ? 0 : std::stoi(br.substr(comma + 1), &n2);
      if (n1 != comma || n2 != br.size() - comma - 1) o.baseline_rank_id = 0;
    } catch (const std::exception&) {
      o.baseline_rank_id = 0;
    }
    if (o.baseline_rank_id < 1 || o.baseline_rank_exp < 1 || o.baseline_rank_id > 10000 || o.baseline_rank_exp > 10000)
      throw mg::UsageError(mg::msg("meshgrad eval: --baseline-ranks expects ID,EXP (two integers in 1..10000), got '",
                                   mg::printable(br), "'"));
  }
  if (b != "none") {
    std::stringstream ss(b);
    std::string item;
    while (std::getline(ss, item, ','))
      if (!item.empty()) o.baselines.push_back(item);
  }
  mg::eval::run_eval(o);
  std::printf("%s/report.md\n", (o.out.empty() ? o.runs[0] + "/eval" : o.out).c_str());
  return 0;
}

mg::cli::Command reg{"eval", "Table 1 metrics, baselines and report figures for trained runs", run};

}  // namespace
}  // namespace cmd_eval
