// The training-side reader: manifest validation and normalisation (batching is training's,
// tests/models/batching_test.cpp).
#include <doctest/doctest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "data_test_util.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/npy.hpp"
#include "models/data/loader.hpp"
#include "models/data/prepare.hpp"

using namespace mg;

namespace {
std::string make_prep(const std::string& root) {
  test::write_grid_fwh(root + "/d", 6, 3);
  data::PrepareOptions o;
  o.data = root + "/d";
  o.out = root + "/prep";
  o.test_identities = 2;
  o.augment = 5;
  o.quiet = true;
  data::prepare(o);
  return o.out;
}
}  // namespace

TEST_CASE("loader: normalisation maps the training range to [-0.9, 0.9] and back") {
  auto prep = make_prep(test::scratch_dir("loader-norm"));
  auto p = data::PreparedData::open(prep);
  const int V = p.vertices();
  const auto& n = p.normalisation();
  std::vector<float> x(size_t(V) * 9), back(x.size());
  float lo = 1, hi = -1;
  std::vector<const float*> stats_rows = {p.G_mean()};
  for (int k : p.train_meshes()) stats_rows.push_back(p.G(k));
  for (int t = 0; t < p.expression_targets(); ++t) stats_rows.push_back(p.G_exp_target(t));
  for (int a = 0; a < p.augmented(); ++a) stats_rows.push_back(p.G_aug(a));
  for (const float* g : stats_rows) {
    n.normalise(g, x.data(), 1);
    for (float v : x) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    n.denormalise(x.data(), back.data(), 1);
    for (size_t d = 0; d < x.size(); ++d) REQUIRE(std::abs(back[d] - g[d]) <= 1e-5f * std::abs(g[d]) + 1e-6f);
  }
  CHECK(lo >= -0.9f - 1e-6f);
  CHECK(hi <= 0.9f + 1e-6f);
  CHECK(lo < -0.89f);
  CHECK(hi > 0.89f);
  auto s = n.scale();
  CHECK(s.size() == size_t(V) * 9);
  // centre() and scale() are the same map written as x = x̂ · scale + centre.
  const auto c = n.centre();
  REQUIRE(c.size() == s.size());
  n.normalise(p.G(p.train_meshes()[0]), x.data(), 1);
  n.denormalise(x.data(), back.data(), 1);
  for (size_t d = 0; d < x.size(); ++d)
    REQUIRE(std::abs(x[d] * s[d] + c[d] - back[d]) <= 1e-5f * std::abs(back[d]) + 1e-6f);
}

TEST_CASE("loader: a damaged PREP is refused with the file and the key") {
  auto prep = make_prep(test::scratch_dir("loader-bad"));
  std::ifstream in(prep + "/manifest.json");
  auto good = nlohmann::json::parse(in);
  auto with = [&](const nlohmann::json& j) { test::write_text(prep + "/manifest.json", j.dump()); };

  auto j = good;
  j["counts"].erase("vertices");
  with(j);
  CHECK_THROWS_WITH_AS(data::PreparedData::open(prep), doctest::Contains("counts.vertices"), mg::Error);
  j = good;
  j["arrays"].erase("dr_exp");
  with(j);
  CHECK_THROWS_WITH_AS(data::PreparedData::open(prep), doctest::Contains("arrays.dr_exp"), mg::Error);
  j = good;
  j["arrays"]["dr"]["shape"][0] = 17;
  with(j);
  CHECK_THROWS_WITH_AS(data::PreparedData::open(prep), doctest::Contains("arrays.dr.shape"), mg::Error);
  with(good);
  test::fs::remove(prep + "/norm_max.npy");
  CHECK_THROWS_WITH_AS(data::PreparedData::open(prep), doctest::Contains("norm_max.npy"), mg::Error);
  std::vector<float> wrong(5 * 9, 0.f);
  mg::write_npy(prep + "/norm_max.npy", {5, 9}, wrong.data());  // right name, wrong shape and dtype
  CHECK_THROWS_WITH_AS(data::PreparedData::open(prep), doctest::Contains("norm_max.npy"), mg::Error);
  CHECK_THROWS_WITH_AS(data::PreparedData::open(prep + "/nothing"), doctest::Contains("manifest.json"), mg::Error);
  // Bad data, not a bad command line: an Error (exit 1) that names the file and the key, never a UsageError.
  j = good;
  j["counts"]["meshes"] = -4;
  with(j);
  try {
    data::PreparedData::open(prep);
    FAIL("a negative count was accepted");
  } catch (const mg::UsageError& e) {
    FAIL("a bad manifest is a usage error: " << e.what());
  } catch (const mg::Error& e) {
    CHECK(std::string(e.what()) == prep + "/manifest.json: counts.meshes: expected a non-negative integer, got -4");
  }
  test::write_text(prep + "/manifest.json", "{\"format\": ");
  const std::string not_json = prep + "/manifest.json: not valid JSON (";
  CHECK_THROWS_WITH_AS(data::PreparedData::open(prep), doctest::Contains(not_json.c_str()), mg::Error);
}
