// synth -> prepare on a small configuration (12 identities × 8 expressions, ~1500 vertices):
// counts, split, triplets, statistics from the training split only, DR round trip, determinism.
#include <doctest/doctest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "data_test_util.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "mesh/metrics.hpp"
#include "models/data/dataset_fwh.hpp"
#include "models/data/ict_model.hpp"
#include "models/data/loader.hpp"
#include "models/data/prepare.hpp"
#include "models/data/synth.hpp"

using namespace mg;

namespace {

data::SynthOptions small_synth(const std::string& out, uint64_t seed = 7, int threads = 2) {
  data::SynthOptions o;
  o.out = out;
  o.model_dir = test::kIct;
  o.identities = 12;
  o.expressions = 8;
  o.seed = seed;
  o.vertices = 1500;
  o.threads = threads;
  o.quiet = true;
  return o;
}

data::PrepareOptions small_prepare(const std::string& data, const std::string& out, int augment = 6) {
  data::PrepareOptions o;
  o.data = data;
  o.out = out;
  o.layout = "fwh";
  o.augment = augment;
  o.threads = 2;
  o.quiet = true;
  return o;
}

double diameter(const mesh::Vertices& V) { return (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm(); }

}  // namespace

TEST_CASE("synth writes the fwh layout in millimetres with meta.json") {
  auto root = test::scratch_dir("synth-layout");
  auto r = data::synthesize(small_synth(root + "/d"));
  CHECK(r.identities == 12);
  CHECK(r.expressions == 8);
  CHECK(r.vertices <= 1500);
  CHECK(r.vertices > 1000);
  auto d = data::read_fwh(root + "/d");
  CHECK(d.identities.size() == 12);
  CHECK(d.expressions.size() == 8);
  CHECK(d.V[0].rows() == r.vertices);
  // Millimetres: the ICT face is ~18 cm wide including the ears.
  double width = d.V[0].col(0).maxCoeff() - d.V[0].col(0).minCoeff();
  CHECK(width > 120.0);
  CHECK(width < 260.0);
  // Identities differ from each other, expressions from the neutral (and by a face-scale amount).
  CHECK(mesh::average_vertex_distance(d.V[0], d.V[8]) > 0.5);
  double e1 = mesh::average_vertex_distance(d.V[0], d.V[1]);
  CHECK(e1 > 0.05);
  CHECK(e1 < 20.0);
  std::ifstream in(root + "/d/meta.json");
  auto meta = nlohmann::json::parse(in);
  CHECK(meta["units"] == "mm");
  CHECK(meta["seed"] == 7);
  CHECK(meta["expressions"].size() == 8);
  CHECK(meta["expressions"][1]["blendshapes"][0]["name"] == "jawOpen");
  CHECK(!test::fs::exists(root + "/d.tmp-" + std::to_string(::getpid())));
}

TEST_CASE("synth is deterministic: same seed same bytes (any thread count), another seed differs") {
  auto root = test::scratch_dir("synth-determinism");
  auto fewer = [&](const std::string& out, uint64_t seed, int threads) {  // determinism needs no big grid
    auto o = small_synth(out, seed, threads);
    o.identities = 4;
    o.expressions = 4;
    return o;
  };
  data::synthesize(fewer(root + "/a", 7, 1));
  data::synthesize(fewer(root + "/b", 7, 2));
  data::synthesize(fewer(root + "/c", 8, 2));
  uint64_t ha = test::hash_tree(root + "/a"), hb = test::hash_tree(root + "/b"), hc = test::hash_tree(root + "/c");
  MESSAGE("hashes " << ha << " " << hb << " " << hc);
  CHECK(ha == hb);
  CHECK(ha != hc);
}

TEST_CASE("prepare: counts, split, triplets, training-only statistics, DR round trip") {
  auto root = test::scratch_dir("prepare");
  data::synthesize(small_synth(root + "/d"));
  auto res = data::prepare(small_prepare(root + "/d", root + "/prep"));
  CHECK(res.train_identities == 10);
  CHECK(res.test_identities == 2);

  auto p = data::PreparedData::open(root + "/prep");
  const int V = p.vertices(), E = 8;
  CHECK(p.meshes() == 96);
  CHECK(p.identities() == 12);
  CHECK(p.expressions() == E);
  CHECK(p.augmented() == 6);
  CHECK(p.train_identities() == std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  CHECK(p.test_identities() == std::vector<int>{10, 11});
  CHECK(p.train_meshes().size() == 80);
  CHECK(p.test_meshes().size() == 16);

  // M_id is the neutral (shape_0) of the same identity; the mesh matches the source file.
  auto src = data::read_fwh(root + "/d");
  for (int k : {0, 13, 47, 95}) {
    int i = k / E;
    CHECK(p.mesh_identity(k) == i);
    CHECK(p.identity_mesh(i) == i * E);
    CHECK((p.identity_mesh_vertices(k) - src.V[size_t(i * E)]).cwiseAbs().maxCoeff() == 0.0);
    CHECK((p.mesh(k) - src.V[size_t(k)]).cwiseAbs().maxCoeff() == 0.0);
  }
  // Reference = mean neutral of the training identities only; M_exp(j) = training mean of M(., j).
  mesh::Vertices ref = mesh::Vertices::Zero(V, 3), exp3 = mesh::Vertices::Zero(V, 3);
  for (int i = 0; i < 10; ++i) {
    ref += src.V[size_t(i * E)];
    exp3 += src.V[size_t(i * E + 3)];
  }
  CHECK((p.reference() - ref / 10.0).cwiseAbs().maxCoeff() < 1e-9);
  CHECK((p.exp_mesh(3) - exp3 / 10.0).cwiseAbs().maxCoeff() < 1e-9);
  CHECK(p.exp_target(11 * E + 3) == 3);

  // Statistics: recomputed over the training arrays they are documented to use, they match;
  // with the test meshes included they would be wider.
  const size_t row = size_t(V) * 9;
  std::vector<double> lo(row, 1e300), hi(row, -1e300), lo_all, hi_all;
  auto extend = [&](const float* g, std::vector<double>& l, std::vector<double>& h) {
    for (size_t x = 0; x < row; ++x) {
      l[x] = std::min(l[x], double(g[x]));
      h[x] = std::max(h[x], double(g[x]));
    }
  };
  for (int k : p.train_meshes()) extend(p.G(k), lo, hi);
  for (int t = 0; t < E; ++t) extend(p.G_exp_target(t), lo, hi);
  extend(p.G_mean(), lo, hi);
  for (int n = 0; n < p.augmented(); ++n) extend(p.G_aug(n), lo, hi);
  CHECK(lo == p.normalisation().min);
  CHECK(hi == p.normalisation().max);
  lo_all = lo;
  hi_all = hi;
  for (int k : p.test_meshes()) extend(p.G(k), lo_all, hi_all);
  CHECK((lo_all != lo || hi_all != hi));

  // Decoding a stored feature reproduces its mesh (up to translation: decode fixes the centroid).
  mesh::DrReference dref = mesh::make_dr_reference(p.reference(), p.faces());
  mesh::DrDecoder dec(dref);
  const double diam = diameter(p.reference());
  for (int k : {0, 5, 50, 90}) {
    mesh::Vertices out = dec.decode(data::PreparedData::to_features(p.G(k), V));
    mesh::Vertices m = p.mesh(k);
    out.rowwise() += m.colwise().mean() - out.colwise().mean();
    double e = mesh::average_vertex_distance(m, out);
    MESSAGE("mesh " << k << ": E_avd " << e << " mm, diameter " << diam << " mm");
    CHECK(e < 1e-3 * diam);
  }
  mesh::Vertices g_bar = dec.decode(data::PreparedData::to_features(p.G_mean(), V));
  CHECK(mesh::average_vertex_distance(g_bar, p.reference()) < 1e-6 * diam);
}
