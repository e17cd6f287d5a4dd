// Codes fitted to a mesh (DrNet::fit_codes, TrainedModel::fit, eval --fit-codes): the fit lowers
// the reconstruction loss it descends, zero steps is the encoder, and the network is unchanged; a
// batched fit is each mesh's own fit.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "models/data/loader.hpp"
#include "models/infer/trained_model.hpp"
#include "tests/models/eval_fixture.hpp"

using namespace mg;

namespace {

// Mean |Ĝ − G| of the network's reconstruction from codes c (normalised units).
double reconstruction_l1(const model::TrainedModel& m, const mesh::Vertices& V, const model::Codes& c) {
  const int64_t n = m.vertices(), d = m.config().model.feature_dim();
  auto G = m.features(V), mean = m.features(m.reference());
  auto p = m.net().decode(ag::Tensor<float>::from({1, int64_t(c.z_id.size())}, c.z_id),
                          ag::Tensor<float>::from({1, int64_t(c.z_exp.size())}, c.z_exp),
                          ag::Tensor<float>::from({1, n, d}, mean));
  double s = 0;
  for (int64_t i = 0; i < n * d; ++i) s += std::abs(double(p.G_hat[i]) - double(G[size_t(i)]));
  return s / double(n * d);
}

// max |a − b| over max |b| of two fits' codes, z_id and z_exp together.
double fit_codes_rel_diff(const model::Codes& a, const model::Codes& b) {
  double diff = 0, size = 0;
  auto add = [&](const std::vector<float>& x, const std::vector<float>& y) {
    REQUIRE(x.size() == y.size());
    for (size_t i = 0; i < x.size(); ++i) {
      diff = std::max(diff, std::abs(double(x[i]) - double(y[i])));
      size = std::max(size, std::abs(double(y[i])));
    }
  };
  add(a.z_id, b.z_id);
  add(a.z_exp, b.z_exp);
  return diff / size;
}

bool fit_codes_equal(const model::Codes& a, const model::Codes& b) { return a.z_id == b.z_id && a.z_exp == b.z_exp; }

}  // namespace

TEST_CASE("models: fitted codes lower the reconstruction loss, zero steps is the encoder, the weights stay") {
  const auto m = model::TrainedModel::open(test::tiny_run());
  const auto prep = data::PreparedData::open(test::tiny_prep());
  const mesh::Vertices V = prep.mesh(prep.test_meshes().back());
  const model::Codes enc = m.encode(V), zero = m.fit(V, {0}), fitted = m.fit(V, {40});
  CHECK(zero.z_id == enc.z_id);
  CHECK(zero.z_exp == enc.z_exp);
  CHECK(fitted.z_id != enc.z_id);
  const double before = reconstruction_l1(m, V, enc), after = reconstruction_l1(m, V, fitted);
  MESSAGE("reconstruction L1 " << before << " -> " << after);
  CHECK(after < before);
  // The network itself is not trained by a fit: encoding again gives the same codes.
  CHECK(m.encode(V).z_id == enc.z_id);
  CHECK(m.fit(V, {40}).z_id == fitted.z_id);  // deterministic
}

TEST_CASE("models: codes fitted to the vertices lower the decoded mesh's squared vertex error") {
  const auto m = model::TrainedModel::open(test::tiny_run());
  const auto prep = data::PreparedData::open(test::tiny_prep());
  const mesh::Vertices V = prep.mesh(prep.test_meshes().back());
  // Mean squared vertex distance with the centroids matched, on the default decode: the fit's
  // objective (it descends along the plain decode's gradient, docs/dr.md "Gradient of the decode").
  auto sq_error = [&](const model::Codes& c) {
    const mesh::Vertices P = m.decode(c);
    const Eigen::RowVector3d t = V.colwise().mean() - P.colwise().mean();
    return ((P.rowwise() + t) - V).rowwise().squaredNorm().mean();
  };
  const model::Codes enc = m.encode(V);
  const model::Codes fv = m.fit(V, {40, 0.02, model::FitLoss::Vertices});
  const model::Codes ff = m.fit(V, {40, 0.02, model::FitLoss::Features});
  const double e0 = sq_error(enc), ev = sq_error(fv), ef = sq_error(ff);
  MESSAGE("mean squared vertex error: encoder " << e0 << ", fitted to the features " << ef << ", to the vertices "
                                                << ev);
  CHECK(ev < e0);
  CHECK(ev < ef);  // each fit is best at its own objective
  CHECK(fv.z_id != ff.z_id);
  CHECK(m.fit(V, {40, 0.02, model::FitLoss::Vertices}).z_exp == fv.z_exp);  // deterministic
}

TEST_CASE("models: a prior on the fitted codes keeps them nearer the encoder's, prior 0 is no prior") {
  const auto m = model::TrainedModel::open(test::tiny_run());
  const auto prep = data::PreparedData::open(test::tiny_prep());
  const mesh::Vertices V = prep.mesh(prep.test_meshes().back());
  const model::Codes enc = m.encode(V);
  // Mean squared distance of the codes from the encoder's, the prior's term.
  auto moved = [&](const model::Codes& c) {
    double s = 0;
    for (size_t i = 0; i < c.z_id.size(); ++i)
      s += std::pow(double(c.z_id[i]) - enc.z_id[i], 2) / double(c.z_id.size());
    for (size_t i = 0; i < c.z_exp.size(); ++i)
      s += std::pow(double(c.z_exp[i]) - enc.z_exp[i], 2) / double(c.z_exp.size());
    return s;
  };
  for (model::FitLoss loss : {model::FitLoss::Features, model::FitLoss::Vertices}) {
    const model::Codes free = m.fit(V, {40, 0.05, loss}), zero = m.fit(V, {40, 0.05, loss, 0.0});
    const model::Codes weak = m.fit(V, {40, 0.05, loss, 0.1}), strong = m.fit(V, {40, 0.05, loss, 100.0});
    CHECK(zero.z_id == free.z_id);
    CHECK(zero.z_exp == free.z_exp);
    const double d_free = moved(free), d_weak = moved(weak), d_strong = moved(strong);
    MESSAGE("codes moved from the encoder's (mean square): free " << d_free << ", prior 0.1 " << d_weak
                                                                  << ", prior 100 " << d_strong);
    CHECK(d_free > 0);
    CHECK(d_weak < d_free);
    CHECK(d_strong < d_weak);
    CHECK(m.fit(V, {40, 0.05, loss, 0.1}).z_id == weak.z_id);  // deterministic
  }
}

TEST_CASE("models: a batched fit is each mesh's one-mesh fit, for both losses and with a prior") {
  const auto m = model::TrainedModel::open(test::tiny_run());
  const auto prep = data::PreparedData::open(test::tiny_prep());
  std::vector<mesh::Vertices> meshes;
  for (int k : prep.test_meshes())
    if (meshes.size() < 5) meshes.push_back(prep.mesh(k));
  REQUIRE(meshes.size() == 5);
  for (model::FitLoss loss : {model::FitLoss::Features, model::FitLoss::Vertices})
    for (double prior : {0.0, 0.3}) {
      const model::FitOptions opt{20, 0.05, loss, prior};
      const std::vector<model::Codes> batched = m.fit(meshes, opt);
      REQUIRE(batched.size() == meshes.size());
      std::vector<double> rel;
      for (size_t b = 0; b < meshes.size(); ++b) {
        const model::Codes alone = m.fit(meshes[b], opt);
        CHECK(!fit_codes_equal(alone, m.encode(meshes[b])));  // the fit moved the codes
        rel.push_back(fit_codes_rel_diff(batched[b], alone));
      }
      std::sort(rel.begin(), rel.end());
      MESSAGE("fit loss " << (loss == model::FitLoss::Vertices ? "vertices" : "features") << ", prior " << prior
                          << ": batched against one-mesh fits, relative difference median " << rel[2] << ", max "
                          << rel.back());
      if (loss == model::FitLoss::Vertices) {
        CHECK(rel.back() < 1e-5);  // a smooth objective: the GEMMs' rounding and nothing more
      } else {
        // The L1's gradient jumps where a residual crosses zero, so a rounding-level difference
        // can flip one feature's sign in some step and move that mesh's codes by about 1/(V·d)
        // of a step (1e-4 here); the other meshes stay at the rounding.
        CHECK(rel[2] < 1e-5);
        CHECK(rel.back() < 1e-3);
      }
      // Deterministic: the same batch gives the same numbers, bit for bit.
      const std::vector<model::Codes> again = m.fit(meshes, opt);
      for (size_t b = 0; b < meshes.size(); ++b) CHECK(fit_codes_equal(again[b], batched[b]));
    }
}

TEST_CASE("models: a batched fit of one mesh is the one-mesh fit, of none is nothing, of another topology names it") {
  const auto m = model::TrainedModel::open(test::tiny_run());
  const auto prep = data::PreparedData::open(test::tiny_prep());
  const mesh::Vertices V = prep.mesh(prep.test_meshes().front());
  const model::FitOptions opt{10, 0.05, model::FitLoss::Features};
  const std::vector<model::Codes> one = m.fit(std::vector<mesh::Vertices>{V}, opt);
  REQUIRE(one.size() == 1);
  CHECK(fit_codes_equal(one[0], m.fit(V, opt)));
  CHECK(m.fit(std::vector<mesh::Vertices>{}, opt).empty());
  const mesh::Vertices other = V.topRows(V.rows() - 1);
  CHECK_THROWS_WITH_AS(m.fit(std::vector<mesh::Vertices>{V, V, other}, opt), doctest::Contains("mesh 2"), Error);
}
