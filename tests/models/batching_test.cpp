// Training's one batching path (models/train/train_stage.hpp): the seeded order of an epoch, the
// triplets of the prepared meshes and the rule for a neutral augmented identity.
#include <doctest/doctest.h>

#include <algorithm>

#include "models/train/feature_source.hpp"
#include "models/train/train.hpp"
#include "models/train/train_stage.hpp"
#include "train_fixture.hpp"

using namespace mg;
using namespace mg::model;

TEST_CASE("batching: an epoch's order is a permutation drawn from its own generator only") {
  auto order = [](uint64_t epoch) {
    ag::Rng rng = ag::Rng(5).split(100).split(epoch);
    return epoch_order(13, rng);
  };
  const auto e0 = order(0), e1 = order(1);
  CHECK(e0 == order(0));  // the same epoch draws the same order, whatever ran before it
  CHECK(e0 != e1);
  auto sorted = e0;
  std::sort(sorted.begin(), sorted.end());
  for (size_t i = 0; i < sorted.size(); ++i) CHECK(sorted[i] == i);
}

TEST_CASE("batching: prepared meshes as (G, G_id, G_exp), a neutral augmented identity as (G_aug, G_aug, mean)") {
  const data::PreparedData prep = data::PreparedData::open(test::tiny_prep());
  const FeatureSource src(prep, FeatureKind::DR);
  const StageSamples s = stage_samples(prep, validation_identities(prep.train_identities(), 0.1), true);
  std::vector<size_t> order;  // a prepared mesh, then a neutral augmented identity
  for (size_t i = 0; i < s.train.size() && order.size() < 2; ++i)
    if (s.train[i].augmented == !order.empty()) order.push_back(i);
  REQUIRE(order.size() == 2);
  Batch<float> b;
  pack_batch(src, s.train, order, 0, 2, b);
  const size_t row = size_t(src.row());
  REQUIRE(size_t(b.G.numel()) == 2 * row);
  std::vector<float> want(row);
  const int k = s.train[order[0]].index, n = s.train[order[1]].index;
  src.G(k, want.data());
  CHECK(std::equal(want.begin(), want.end(), b.G.data()));
  src.G_id(k, want.data());
  CHECK(std::equal(want.begin(), want.end(), b.G_id.data()));
  src.G_exp(k, want.data());
  CHECK(std::equal(want.begin(), want.end(), b.G_exp.data()));
  src.G_aug(n, want.data());
  CHECK(std::equal(want.begin(), want.end(), b.G.data() + row));
  CHECK(std::equal(want.begin(), want.end(), b.G_id.data() + row));
  src.G_mean(want.data());
  CHECK(std::equal(want.begin(), want.end(), b.G_exp.data() + row));
  // And the normalisation is the prepared one: the raw feature mapped through centre and scale.
  const auto& norm = prep.normalisation();
  const std::vector<float> centre = norm.centre(), scale = norm.scale();
  src.G(k, want.data());
  double worst = 0;
  for (size_t d = 0; d < row; ++d)
    worst = std::max(worst, std::abs(double(want[d]) * scale[d] + centre[d] - double(prep.G(k)[d])));
  CHECK(worst < 1e-4);
}
