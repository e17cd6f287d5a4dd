// Augmentation (paper §3.4; docs/data.md): the polar coefficients and the decoded augmented identities.
#include <doctest/doctest.h>

#include <cmath>
#include <set>

#include "data_test_util.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/topology.hpp"
#include "mesh/validate.hpp"
#include "models/data/augment.hpp"
#include "models/data/loader.hpp"
#include "models/data/prepare.hpp"

using namespace mg;

TEST_CASE("augmentation coefficients: m distinct training identities, a_k >= 0, |a| = r in [0.5, 1.2]") {
  std::vector<int> train = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
  double r_min = 10, r_max = 0;
  std::vector<double> mean(5, 0.0);
  const int draws = 20000;
  for (int n = 0; n < draws; ++n) {
    auto d = data::draw_augmentation(42, uint64_t(n), train, 5);
    REQUIRE(d.coefficients.size() == 5);
    REQUIRE(std::set<int>(d.sources.begin(), d.sources.end()).size() == 5);
    double sq = 0;
    for (size_t k = 0; k < 5; ++k) {
      REQUIRE(d.coefficients[k] >= 0.0);
      REQUIRE(d.sources[k] >= 0);
      REQUIRE(d.sources[k] <= 9);
      sq += d.coefficients[k] * d.coefficients[k];
      mean[k] += d.coefficients[k] / draws;
    }
    double r = std::sqrt(sq);
    REQUIRE(r == doctest::Approx(d.r).epsilon(1e-12));
    REQUIRE(r >= 0.5);
    REQUIRE(r <= 1.2);
    r_min = std::min(r_min, r);
    r_max = std::max(r_max, r);
  }
  // The draws fill the range (U(0.5, 1.2)), and the same (seed, n) gives the same draw.
  CHECK(r_min < 0.51);
  CHECK(r_max > 1.19);
  auto a = data::draw_augmentation(42, 17, train, 5), b = data::draw_augmentation(42, 17, train, 5);
  CHECK(a.sources == b.sources);
  CHECK(a.coefficients == b.coefficients);
  // The polar map: θ_1 = 0 puts everything on a_1; θ = π/2 everywhere on a_m.
  auto e1 = data::polar_to_cartesian(0.8, {0, 0.3, 0.2, 0.1});
  CHECK(e1[0] == doctest::Approx(0.8));
  CHECK(std::abs(e1[4]) < 1e-15);
  auto em = data::polar_to_cartesian(1.0, {M_PI / 2, M_PI / 2, M_PI / 2, M_PI / 2});
  CHECK(em[4] == doctest::Approx(1.0));
  CHECK(std::abs(em[0]) < 1e-15);
}

TEST_CASE("signed augmentation: the paper's draw with a random sign per coefficient, every sign pattern") {
  std::vector<int> train = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
  std::set<int> patterns;
  for (int n = 0; n < 2000; ++n) {
    auto plain = data::draw_augmentation(42, uint64_t(n), train, 5);
    auto s = data::draw_augmentation(42, uint64_t(n), train, 5, true);
    REQUIRE(s.sources == plain.sources);
    REQUIRE(s.r == plain.r);
    int pattern = 0;
    for (size_t k = 0; k < 5; ++k) {
      REQUIRE(std::abs(s.coefficients[k]) == plain.coefficients[k]);
      if (s.coefficients[k] < 0) pattern |= 1 << k;
    }
    patterns.insert(pattern);
    auto again = data::draw_augmentation(42, uint64_t(n), train, 5, true);
    REQUIRE(again.coefficients == s.coefficients);
  }
  CHECK(patterns.size() == 32);  // all 2^5 sign patterns occur in 2000 draws
}

TEST_CASE("every augmented identity decodes to a valid mesh of the same topology") {
  auto root = test::scratch_dir("augment");
  test::write_grid_fwh(root + "/d", 7, 2, 9);
  data::PrepareOptions o;
  o.data = root + "/d";
  o.out = root + "/prep";
  o.augment = 40;
  o.test_identities = 2;
  o.quiet = true;
  data::prepare(o);
  auto p = data::PreparedData::open(o.out);
  REQUIRE(p.augmented() == 40);
  mesh::DrReference ref = mesh::make_dr_reference(p.reference(), p.faces());
  mesh::DrDecoder dec(ref);
  for (int n = 0; n < p.augmented(); ++n) {
    mesh::Mesh m{dec.decode(data::PreparedData::to_features(p.G_aug(n), p.vertices())), p.faces(), {}};
    REQUIRE(m.V.allFinite());
    CHECK_MESSAGE(!mesh::find_mesh_defect(m.V, m.F).has_value(), "augmented identity " << n);
    CHECK(mesh::same_topology(m, mesh::Mesh{p.reference(), p.faces(), {}}).empty());
  }
  // The augmented features are not copies of one training identity.
  CHECK(std::abs(p.G_aug(0)[0] - p.G_aug(1)[0]) + std::abs(p.G_aug(0)[5] - p.G_aug(1)[5]) > 0);
}
