// meshgrad eval in-process on tiny trained runs: metrics.json holds every method and number,
// report.md's Table 1 is read from it, the figures are real PNGs; plus the line-plot rasteriser.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <filesystem>

#include "mesh/metrics.hpp"
#include "models/data/loader.hpp"
#include "models/eval/evaluate.hpp"
#include "mesh/render/plot.hpp"
#include "tests/models/eval_check.hpp"
#include "tests/models/eval_fixture.hpp"

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#endif
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

using namespace mg;
namespace fs = std::filesystem;

TEST_CASE("eval: metrics.json, Table 1 from it, baselines, PCA and autoencoder dashes, figures are PNGs") {
  eval::EvalOptions o;
  o.runs = {test::tiny_run(), test::tiny_branch_vae_run()};
  o.prep = test::tiny_prep();
  o.baselines = {"bilinear", "linear", "pca"};
  o.out = test::models_tmp() + "/eval";
  o.figure_meshes = 2;
  o.quiet = true;
  eval::run_eval(o);

  const auto metrics = nlohmann::json::parse(test::slurp(o.out + "/metrics.json"));
  const std::string report = test::slurp(o.out + "/report.md");
  REQUIRE(metrics["methods"].size() == 5);
  const auto& d = metrics["data"];
  CHECK(d["test_identities"].size() == 2);
  CHECK(d["test_meshes"] == 10);  // 2 identities x 5 expressions
  CHECK(d["vertices"].get<int>() > 0);

  // Both protocols; every number finite; intervals around the mean; per-identity values; the
  // decomposing methods have one E_id value per test identity and one E_exp value per expression.
  for (auto& m : metrics["methods"])
    for (const char* p : {"authors", "centroid"}) {
      const auto& x = m[p];
      CHECK(x["E_avd"]["values"].size() == 10);
      CHECK(x["E_avd"]["per_identity"].size() == 2);
      CHECK(x["E_sed"]["per_identity"].size() == 2);
      CHECK(x["E_avd"]["mean"].get<double>() >= 0);
      CHECK(std::isfinite(x["E_sed"]["mean"].get<double>()));
      for (const char* k : {"E_avd", "E_sed", "E_id", "E_exp"}) {
        if (x[k].is_null()) continue;
        const double lo = x[k]["ci95"][0], hi = x[k]["ci95"][1], mean = x[k]["mean"];
        CHECK_MESSAGE((lo <= mean + 1e-12 && mean <= hi + 1e-12), m["label"], " ", p, " ", k);  // 2 identities: always
      }
      if (m["label"] == "One-branch VAE" || m["kind"] == "pca") {
        CHECK(x["E_id"].is_null());
        CHECK(x["E_exp"].is_null());
        continue;
      }
      CHECK(x["E_id"]["values"].size() == 2);
      CHECK(x["E_exp"]["values"].size() == 5);
      std::vector<double> v = x["E_exp"]["values"];
      CHECK(x["E_exp"]["median"].get<double>() == doctest::Approx(mesh::median_of(v)));
    }
  CHECK(metrics["protocols"]["bootstrap"]["resamples"] == 2000);
  CHECK(metrics["protocols"]["authors"]["front_face"].is_null() ==
        data::PreparedData::open(o.prep).front_face().empty());

  const auto labels = test::check_table_against_metrics(report, metrics);
  for (const char* l : {"Ours", "One-branch VAE", "Bilinear (8 x 4)", "Linear composite (8 x 4)", "PCA (8)", "FLAME"})
    CHECK_MESSAGE(std::find(labels.begin(), labels.end(), l) != labels.end(), l);
  CHECK(report.find("licence-gated") != std::string::npos);
  CHECK(report.find("## Decomposition against the bilinear model (authors' protocol)") != std::string::npos);

  // Baselines: fitted on the 12 training identities minus the 2 that training validates on
  // (validation_fraction 0.1), the first run's latent sizes (8, 4) as ranks.
  CHECK(metrics["baselines"]["identities"].size() == 10);
  for (auto& m : metrics["methods"])
    if (m["kind"] == "bilinear" || m["kind"] == "linear") {
      CHECK(m["config"]["rank_id"] == 8);
      CHECK(m["config"]["rank_exp"] == 4);
      CHECK(m["config"]["identities"] == 10);
    }
  const auto ranks = test::table_rows(report, "## Baselines' ranks");
  REQUIRE(ranks.size() == 2);
  CHECK(ranks[0][1] == "8");
  CHECK(ranks[0][2] == "4");
  // PCA: whole-face, as many components as the first autoencoder run's latent_ae (8, not the first
  // run's 8 + 4), fitted on all 50 meshes of the same 10 identities; dashes for E_id / E_exp.
  const auto& pca = metrics["methods"][4];
  CHECK(pca["label"] == "PCA (8)");
  CHECK(pca["kind"] == "pca");
  CHECK(pca["config"]["rank"] == 8);
  CHECK(pca["config"]["requested_rank"] == 8);
  CHECK(pca["config"]["requested_from"] == "latent_ae of " + test::tiny_branch_vae_run());
  CHECK(pca["config"]["meshes"] == 50);
  CHECK(pca["config"]["identities"] == 10);
  CHECK(metrics["baselines"]["requested_rank_pca"] == 8);
  for (const char* p : {"authors", "centroid"}) {
    bool found = false;
    for (auto& row : test::table_rows(report, test::table1_heading(p)))
      if (row[0] == "PCA (8)") {
        found = true;
        for (int c = 7; c < 13; ++c) CHECK_MESSAGE(row[size_t(c)] == "-", p, " column ", c);
      }
    CHECK_MESSAGE(found, p);
  }
  CHECK(report.find("- PCA (8): whole-face rank 8, requested 8 (latent_ae of ") != std::string::npos);
  CHECK(std::isfinite(pca["authors"]["E_avd"]["mean"].get<double>()));

  // Linearity: the full-rank bilinear projection reproduces the training tensor; the additive fit
  // leaves a residual in (0, 1].
  const auto& fits = metrics["linearity"]["fits"];
  REQUIRE(fits.size() == 4);
  CHECK(fits[2]["rank_id"] == 10);
  CHECK(fits[2]["rank_exp"] == 5);
  CHECK(fits[2]["train"].get<double>() < 1e-9);
  CHECK(fits[3]["train"].get<double>() > 0);
  CHECK(fits[3]["train"].get<double>() <= 1);
  for (auto& f : fits) CHECK(f["test"].get<double>() > 0);

  const auto& files = metrics["figures"]["files"];
  for (const char* f : {"decomposition", "interpolation", "transfer", "reconstruction_error", "curves_0", "curves_1"}) {
    REQUIRE_MESSAGE(files.contains(f), f);
    const std::string path = o.out + "/" + files[f].get<std::string>();
    int w = 0, h = 0, n = 0;
    unsigned char* px = stbi_load(path.c_str(), &w, &h, &n, 3);
    CHECK_MESSAGE(px != nullptr, path);
    CHECK(w > 100);
    CHECK(h > 100);
    stbi_image_free(px);
    CHECK_MESSAGE(report.find("](" + files[f].get<std::string>() + ")") != std::string::npos, f);
  }
  CHECK(metrics["figures"]["transfer"].size() >= 2);
}

TEST_CASE("eval: metrics of `meshgrad eval --baselines pca`: the rank rule, and unknown names are usage errors") {
  // The first autoencoder run's latent_ae wherever it stands; without one, the first run's
  // latent_id + latent_exp (the tiny disentangled run: 8 + 4).
  std::string from;
  CHECK(eval::pca_rank({test::tiny_run()}, &from) == 12);
  CHECK(from == "latent_id + latent_exp of " + test::tiny_run());
  CHECK(eval::pca_rank({test::tiny_branch_vae_run(), test::tiny_run()}, &from) == 8);
  CHECK(from == "latent_ae of " + test::tiny_branch_vae_run());
  CHECK(eval::pca_rank({test::tiny_run(), test::tiny_branch_vae_run()}, &from) == 8);
  CHECK(from == "latent_ae of " + test::tiny_branch_vae_run());
  // Through the real CLI: a usage error (exit 2) before any work, listing the valid names.
  const int rc = test::run_cli("eval --run " + test::tiny_run() + " --prep " + test::tiny_prep() + " --out " +
                               test::models_tmp() + "/eval-pca --baselines pca,pcb --quiet");
  CHECK(WIFEXITED(rc));
  CHECK(WEXITSTATUS(rc) == 2);
  CHECK(test::cli_log().find("unknown baseline 'pcb' (expected bilinear, linear, pca, flame)") != std::string::npos);
}

TEST_CASE("eval: report verdict follows the numbers in metrics.json, with the intervals") {
  // A hand-made metrics object: the report must state plainly when ours is not lower.
  auto stat = [](double mean, double lo, double hi) {
    return nlohmann::json{
        {"mean", mean}, {"median", mean}, {"ci95", {lo, hi}}, {"values", {mean}}, {"per_identity", {mean}}};
  };
  const auto good = stat(0.5, 0.4, 0.6), worse = stat(0.9, 0.7, 1.1), near = stat(0.55, 0.45, 0.65);
  nlohmann::json net_cfg = {{"model",
                             {{"variant", "disentangled"},
                              {"features", "dr"},
                              {"fusion", true},
                              {"latent_id", 8},
                              {"latent_exp", 4},
                              {"latent_ae", 75},
                              {"cheb_order", 3}}},
                            {"train", {{"stages", {{"id", {{"epochs", 1}, {"lr", 1e-3}, {"batch", 1}}}}}}}};
  nlohmann::json proto_ours = {{"E_avd", near}, {"E_sed", good}, {"E_id", worse}, {"E_exp", good}};
  nlohmann::json proto_bil = {{"E_avd", good}, {"E_sed", good}, {"E_id", good}, {"E_exp", worse}};
  nlohmann::json describe = {{"E_avd", "a"}, {"E_sed", "b"}, {"E_id_E_exp", "c"}};
  nlohmann::json m = {{"data",
                       {{"prep", "P"},
                        {"layout", "fwh"},
                        {"identities", 3},
                        {"expressions", 2},
                        {"meshes", 6},
                        {"train_identities", {"a", "b"}},
                        {"test_identities", {"c"}},
                        {"test_meshes", 2},
                        {"augmented_identities", 0},
                        {"vertices", 10},
                        {"faces", 12},
                        {"units", "mm"},
                        {"alignment", "two"}}},
                      {"protocols",
                       {{"authors", describe},
                        {"centroid", describe},
                        {"bootstrap", {{"resamples", 2000}, {"seed", 2019}, {"statistics", "s"}}}}},
                      {"methods",
                       {{{"label", "Ours"},
                         {"kind", "network"},
                         {"source", "R"},
                         {"config", net_cfg},
                         {"authors", proto_ours},
                         {"centroid", proto_ours}},
                        {{"label", "Bilinear (2 x 2)"},
                         {"kind", "bilinear"},
                         {"source", "B"},
                         {"config",
                          {{"rank_id", 2},
                           {"rank_exp", 2},
                           {"requested_rank_id", 8},
                           {"requested_rank_exp", 4},
                           {"identities", 2},
                           {"expressions", 2}}},
                         {"authors", proto_bil},
                         {"centroid", proto_bil}}}},
                      {"baselines",
                       {{"identities", {"a", "b"}},
                        {"requested_rank_id", 8},
                        {"requested_rank_exp", 4},
                        {"rule", "r"},
                        {"validation_fraction", 0.1}}},
                      {"flame", "not available"},
                      {"runs", nlohmann::json::array()},
                      {"figures", {{"files", nlohmann::json::object()}, {"transfer", nlohmann::json::array()}}}};
  m["protocols"]["authors"]["front_face"] = nullptr;
  const std::string r = eval::render_report(m);
  CHECK(r.find("E_id: Ours 0.9 [0.7, 1.1] vs bilinear 0.5 [0.4, 0.6] — **ours is NOT lower") != std::string::npos);
  CHECK(r.find("the 95% intervals do not overlap") != std::string::npos);
  CHECK(r.find("E_exp: Ours 0.5 [0.4, 0.6] vs bilinear 0.9 [0.7, 1.1] — ours is lower") != std::string::npos);
  CHECK(r.find("E_avd: Ours 0.55 [0.45, 0.65] vs bilinear 0.5 [0.4, 0.6] — **ours is NOT lower") != std::string::npos);
  CHECK(r.find("the 95% intervals overlap") != std::string::npos);
  CHECK(r.find("Kabsch over the whole face, no front-face mask") != std::string::npos);
  CHECK(r.find("| Bilinear (2 x 2) | 2 | 2 | 8 x 4 | 2 identities x 2 expressions |") != std::string::npos);
  test::check_table_against_metrics(r, m);
}

TEST_CASE("eval: line plot draws each series in its colour inside the image") {
  plot::PlotOptions o;
  o.width = 200;
  o.height = 120;
  const mesh::Rgb red{220, 0, 0}, blue{0, 0, 220};
  const auto img = plot::line_plot({{"a", {10, 1, 0.1}, red}, {"b", {5, 5, 5}, blue}}, o);
  REQUIRE(img.width == 200);
  int reds = 0, blues = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) reds += img.at(x, y) == red, blues += img.at(x, y) == blue;
  CHECK(reds > 50);  // a 2 px line across the plot plus its legend swatch
  CHECK(blues > 50);
  CHECK_THROWS(plot::line_plot({{"a", {}, red}}, o));
}
