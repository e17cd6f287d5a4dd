// Codes fitted to a mesh (DrNet::fit_codes, TrainedModel::fit, eval --fit-codes): the fit lowers
// the reconstruction loss it descends, zero steps is the encoder, and the network is unchanged.
#include <doctest/doctest.h>

#include <cmath>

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
