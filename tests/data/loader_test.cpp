// The training-side reader: manifest validation, normalisation, seeded batch iteration.
#include <doctest/doctest.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <set>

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
}

TEST_CASE("loader: batches of (G, G_id, G_exp), one seeded permutation per epoch") {
  auto prep = make_prep(test::scratch_dir("loader-batches"));
  auto p = data::PreparedData::open(prep);
  const size_t row = size_t(p.vertices()) * 9;
  data::BatchIterator it(p, data::BatchSource::Train, 4, 11), again(p, data::BatchSource::Train, 4, 11);
  CHECK(it.items() == 12);
  CHECK(it.batches_per_epoch() == 3);
  auto epoch_order = [](data::BatchIterator& b, int e) {
    b.start_epoch(e);
    data::Batch batch;
    std::vector<int> order;
    while (b.next(batch)) order.insert(order.end(), batch.index.begin(), batch.index.end());
    return order;
  };
  auto e0 = epoch_order(it, 0), e1 = epoch_order(it, 1), e0b = epoch_order(again, 0);
  CHECK(e0 == e0b);
  CHECK(e0 != e1);
  auto sorted = e0;
  std::sort(sorted.begin(), sorted.end());
  CHECK(sorted == p.train_meshes());

  data::Batch b;
  it.start_epoch(3);
  REQUIRE(it.next(b));
  CHECK(b.size == 4);
  CHECK(b.G.size() == 4 * row);
  std::vector<float> want(row);
  int k = b.index[1];
  p.normalisation().normalise(p.G_id(k), want.data(), 1);
  CHECK(std::equal(want.begin(), want.end(), b.G_id.begin() + long(row)));
  p.normalisation().normalise(p.G_exp(k), want.data(), 1);
  CHECK(std::equal(want.begin(), want.end(), b.G_exp.begin() + long(row)));

  data::BatchIterator test_it(p, data::BatchSource::Test, 5, 1, false), aug(p, data::BatchSource::Augmented, 2, 1);
  CHECK(test_it.items() == 6);
  REQUIRE(test_it.next(b));
  CHECK(b.index == std::vector<int>{12, 13, 14, 15, 16});
  REQUIRE(aug.next(b));
  CHECK(b.G == b.G_id);
  p.normalisation().normalise(p.G_mean(), want.data(), 1);
  CHECK(std::equal(want.begin(), want.end(), b.G_exp.begin()));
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
}
