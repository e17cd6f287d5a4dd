// The evaluation protocols and intervals (docs/evaluation.md): the authors' protocol (Kabsch over
// the front face) does not charge a rigidly moved reconstruction, the centroid protocol does; the
// bootstrap of a constant sample is that constant; baseline ranks are clamped and reported.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>

#include "mesh/rigid_align.hpp"
#include "models/eval/evaluate.hpp"
#include "tests/models/train_fixture.hpp"

using namespace mg;
namespace fs = std::filesystem;

namespace {

// tiny_prep's dataset again, with a front_face.txt (the vertices in front of the reference's
// centroid, written in descending order as the authors' unsorted file would be).
const std::string& front_face_prep() {
  static const std::string prep = [] {
    const std::string root = test::models_tmp(), data = root + "/synth-ff";
    const auto ref = data::PreparedData::open(test::tiny_prep()).reference();
    fs::copy(root + "/synth", data, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
    std::ofstream f(data + "/front_face.txt");
    const double z0 = ref.col(2).mean();
    for (long v = ref.rows() - 1; v >= 0; --v)
      if (ref(v, 2) > z0) f << v << "\r\n";
    f.close();
    REQUIRE(test::run_cli("prepare --data " + data + " --layout fwh --out " + root +
                          "/prep-ff --test-identities 2 --augment 8 --quiet") == 0);
    return root + "/prep-ff";
  }();
  return prep;
}

mesh::Vertices rotated(const mesh::Vertices& V, int k) {
  mesh::RigidTransform T;
  T.R = Eigen::AngleAxisd(0.05 + 0.02 * k, Eigen::Vector3d(0.2, 1.0, -0.3 + 0.1 * k).normalized()).toRotationMatrix();
  T.t << 3.0 + k, -2.0, 1.5 * k;
  return mesh::apply_rigid(T, V);
}

}  // namespace

TEST_CASE("eval protocols: Kabsch over the front face charges a rigidly moved reconstruction nothing, centroids do") {
  const auto prep = data::PreparedData::open(front_face_prep());
  const auto& ff = prep.front_face();
  REQUIRE(ff.size() >= 3);
  REQUIRE(int(ff.size()) < prep.vertices());
  CHECK(std::is_sorted(ff.begin(), ff.end()));
  // Each reconstruction: the test mesh rotated and moved, and off the front face pushed away
  // (the authors' protocol neither fits nor measures there). Identity meshes: identity i's neutral,
  // a different rigid motion per expression; expression meshes: the expression target, a different
  // motion per identity. Perfect decompositions up to rigid motion.
  eval::MethodOutputs m;
  m.label = "rigid";
  std::vector<bool> front(size_t(prep.vertices()), false);
  for (int v : ff) front[size_t(v)] = true;
  const auto& tm = prep.test_meshes();
  for (size_t t = 0; t < tm.size(); ++t) {
    const int k = tm[t], e = prep.mesh_expression(k);
    mesh::Vertices rec = rotated(eval::centred(prep.mesh(k)), int(t));
    for (int v = 0; v < prep.vertices(); ++v)
      if (!front[size_t(v)]) rec(v, 0) += 4.0;
    m.full.push_back(rec);
    m.identity.push_back(rotated(prep.identity_mesh_vertices(k), e));
    m.expression.push_back(rotated(prep.exp_mesh(prep.exp_target(k)), prep.mesh_identity(k)));
  }
  const auto draws = eval::bootstrap_draws(int(prep.test_identities().size()), {});
  const auto a = eval::protocol_metrics(m, prep, eval::Protocol::Authors, draws, 0.95);
  const auto b = eval::protocol_metrics(m, prep, eval::Protocol::Centroid, draws, 0.95);
  for (const char* k : {"E_avd", "E_id", "E_exp"}) {
    CHECK_MESSAGE(a[k]["mean"].get<double>() < 1e-9, k);
    CHECK_MESSAGE(a[k]["ci95"][1].get<double>() < 1e-9, k);
    CHECK_MESSAGE(b[k]["mean"].get<double>() > 0.05, k);  // mm: the rotations cost the centroid protocol
  }
  CHECK(b["E_avd"]["mean"].get<double>() > 1.0);  // includes the 4 mm push off the front face
  CHECK(a["E_sed"]["mean"].get<double>() == doctest::Approx(b["E_sed"]["mean"].get<double>()).epsilon(1e-9));

  const auto d = eval::protocol_description(prep, {});
  CHECK(d["authors"]["front_face"]["vertices"] == ff.size());
  CHECK(d["authors"]["E_avd"].get<std::string>().find("front-face vertices") != std::string::npos);
  const auto none = eval::protocol_description(data::PreparedData::open(test::tiny_prep()), {});
  if (data::PreparedData::open(test::tiny_prep()).front_face().empty())
    CHECK(none["authors"]["E_avd"].get<std::string>().find("every vertex (PREP has no front_face.npy)") !=
          std::string::npos);
}

TEST_CASE("eval bootstrap: a constant sample gives exactly that constant, and draws are deterministic") {
  const auto draws = eval::bootstrap_draws(3, {});
  REQUIRE(draws.size() == 2000);
  CHECK(draws == eval::bootstrap_draws(3, {}));
  eval::Bootstrap other;
  other.seed = 7;
  CHECK(draws != eval::bootstrap_draws(3, other));
  for (const double c : {0.1, 1.0 / 3.0, 2.718281828459045}) {
    const std::vector<double> v(7, c);
    const std::vector<int> owner{0, 0, 1, 1, 1, 2, 2};
    const auto ci = eval::grouped_mean_interval(v, owner, draws, 0.95);
    CHECK(ci[0] == c);
    CHECK(ci[1] == c);
  }
  // Percentiles with linear interpolation: 0..100 gives 2.5 and 97.5.
  std::vector<double> s;
  for (int i = 0; i <= 100; ++i) s.push_back(i);
  const auto p = eval::percentile_interval(s, 0.95);
  CHECK(p[0] == doctest::Approx(2.5));
  CHECK(p[1] == doctest::Approx(97.5));
  // Identical meshes in every expression group: the spread interval is 0 (up to rounding).
  const mesh::Vertices V = mesh::Vertices::Random(5, 3);
  const std::vector<mesh::Vertices> parts(6, V);
  const auto e =
      eval::expression_spread_interval(parts, {{{0, 0}, {1, 1}, {2, 2}}, {{0, 3}, {1, 4}, {2, 5}}}, draws, 0.95);
  CHECK(std::abs(e[0]) < 1e-12);
  CHECK(std::abs(e[1]) < 1e-12);
}

TEST_CASE("eval baselines: fitted on the network's identities, ranks clamped to the data and in the label") {
  const auto prep = data::PreparedData::open(test::tiny_prep());
  const auto ids = eval::baseline_identities(prep, 0.1);  // 12 training identities, 2 validate
  CHECK(ids == std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  const auto b = eval::bilinear_outputs(prep, ids, 50, 25);
  CHECK(b.config["rank_id"] == 10);  // clamped to the 10 identities
  CHECK(b.config["rank_exp"] == 5);  // and the 5 expressions
  CHECK(b.config["requested_rank_id"] == 50);
  CHECK(b.label == "Bilinear (10 x 5)");
  const auto l = eval::linear_outputs(prep, ids, 50, 25);
  CHECK(l.config["rank_id"] == 9);    // N_id - 1 centred neutrals
  CHECK(l.config["rank_exp"] == 25);  // <= N_id (N_exp - 1) = 40: as requested
  CHECK(l.label == "Linear composite (9 x 25)");
  CHECK(b.full.size() == prep.test_meshes().size());
}
