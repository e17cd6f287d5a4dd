// meshgrad eval in-process on tiny trained runs: metrics.json holds every method and number,
// report.md's Table 1 is read from it, the figures are real PNGs; plus the line-plot rasteriser.
#include <doctest/doctest.h>

#include <filesystem>

#include "mesh/metrics.hpp"
#include "models/evaluate.hpp"
#include "models/plot.hpp"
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

TEST_CASE("eval: metrics.json, Table 1 from it, baselines, MeshAE dashes, figures are PNGs") {
  eval::EvalOptions o;
  o.runs = {test::tiny_run(), test::tiny_meshae_run()};
  o.prep = test::tiny_prep();
  o.baselines = {"bilinear", "linear"};
  o.out = test::models_tmp() + "/eval";
  o.figure_meshes = 2;
  o.quiet = true;
  eval::run_eval(o);

  const auto metrics = nlohmann::json::parse(test::slurp(o.out + "/metrics.json"));
  const std::string report = test::slurp(o.out + "/report.md");
  REQUIRE(metrics["methods"].size() == 4);
  const auto& d = metrics["data"];
  CHECK(d["test_identities"].size() == 2);
  CHECK(d["test_meshes"] == 10);  // 2 identities x 5 expressions
  CHECK(d["vertices"].get<int>() > 0);

  // Every number is finite and non-negative; the decomposing methods have one E_id value per test
  // identity and one E_exp value per expression.
  for (auto& m : metrics["methods"]) {
    CHECK(m["E_avd"]["values"].size() == 10);
    CHECK(m["E_avd"]["mean"].get<double>() >= 0);
    CHECK(std::isfinite(m["E_sed"]["mean"].get<double>()));
    if (m["label"] == "MeshAE") {
      CHECK(m["E_id"].is_null());
      continue;
    }
    CHECK(m["E_id"]["values"].size() == 2);
    CHECK(m["E_exp"]["values"].size() == 5);
    std::vector<double> v = m["E_exp"]["values"];
    CHECK(m["E_exp"]["median"].get<double>() == doctest::Approx(mesh::median_of(v)));
  }

  const auto labels = test::check_table_against_metrics(report, metrics);
  for (const char* l : {"Ours", "MeshAE", "Bilinear", "Linear composite", "FLAME"})
    CHECK_MESSAGE(std::find(labels.begin(), labels.end(), l) != labels.end(), l);
  CHECK(report.find("licence-gated") != std::string::npos);

  // Baselines get the first run's latent sizes (8, 4), clamped to the training identities.
  const int n_train = int(d["train_identities"].size());
  for (auto& m : metrics["methods"])
    if (m["kind"] == "bilinear") {
      CHECK(m["config"]["rank_id"] == std::min(8, n_train));
      CHECK(m["config"]["rank_exp"] == 4);
    }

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

TEST_CASE("eval: report verdict follows the numbers in metrics.json") {
  // A hand-made metrics object: the report must state plainly when ours is not lower.
  nlohmann::json stat = {{"mean", 0.5}, {"median", 0.4}, {"values", {0.5}}};
  nlohmann::json worse = {{"mean", 0.9}, {"median", 0.8}, {"values", {0.9}}};
  nlohmann::json net_cfg = {{"model", {{"variant", "disentangled"}, {"features", "dr"}, {"fusion", true},
                                       {"latent_id", 8}, {"latent_exp", 4}, {"latent_ae", 75}, {"cheb_order", 3}}},
                            {"train", {{"stages", {{"id", {{"epochs", 1}, {"lr", 1e-3}, {"batch", 1}}}}}}}};
  nlohmann::json m = {
      {"data", {{"prep", "P"}, {"layout", "fwh"}, {"identities", 3}, {"expressions", 2}, {"meshes", 6},
                {"train_identities", {"a", "b"}}, {"test_identities", {"c"}}, {"test_meshes", 2},
                {"augmented_identities", 0}, {"vertices", 10}, {"faces", 12}, {"units", "mm"}, {"alignment", "centroid"}}},
      {"methods",
       {{{"label", "Ours"}, {"kind", "network"}, {"source", "R"}, {"config", net_cfg}, {"E_avd", stat},
         {"E_sed", stat}, {"E_id", worse}, {"E_exp", stat}},
        {{"label", "Bilinear"}, {"kind", "bilinear"}, {"source", "B"},
         {"config", {{"rank_id", 2}, {"rank_exp", 2}, {"requested_rank_id", 8}, {"requested_rank_exp", 4}}},
         {"E_avd", stat}, {"E_sed", stat}, {"E_id", stat}, {"E_exp", worse}}}},
      {"flame", "not available"},
      {"runs", nlohmann::json::array()},
      {"figures", {{"files", nlohmann::json::object()}, {"transfer", nlohmann::json::array()}}}};
  const std::string r = eval::render_report(m);
  CHECK(r.find("E_id: Ours 0.9 mm vs bilinear 0.5 mm — **ours is NOT lower") != std::string::npos);
  CHECK(r.find("E_exp: Ours 0.5 mm vs bilinear 0.9 mm — ours is lower") != std::string::npos);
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
