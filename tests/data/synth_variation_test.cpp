// synth's performer variation (docs/data.md): identity modes, intensity per (identity,
// expression), the jaw hinge, front_face.txt; all on a few identities at 300 vertices.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <nlohmann/json.hpp>

#include "data_test_util.hpp"
#include "mesh/deformation_transfer.hpp"
#include "mesh/dr_encode.hpp"
#include "mesh/io.hpp"
#include "models/data/data_rng.hpp"
#include "models/data/expression_recipes.hpp"
#include "models/data/synth.hpp"

using namespace mg;

namespace {

constexpr int kVertices = 300;

data::SynthOptions opts(const std::string& out, double jitter, double hinge, int identities = 3, int expressions = 4) {
  data::SynthOptions o;
  o.out = out;
  o.model_dir = test::kIct;
  o.identities = identities;
  o.expressions = expressions;  // shape_1 jaw_open (jawOpen 0.8), shape_2 smile, shape_3 surprise (jawOpen 0.4)
  o.seed = 5;
  o.vertices = kVertices;
  o.threads = 2;
  o.quiet = true;
  o.intensity_jitter = jitter;
  o.jaw_hinge_deg = hinge;
  return o;
}

std::string shape(const std::string& root, int i, int j) {
  return root + "/Tester_" + std::to_string(i + 1) + "/Blendshape/shape_" + std::to_string(j) + ".obj";
}

std::string bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

nlohmann::json meta(const std::string& root) {
  std::ifstream in(root + "/meta.json");
  return nlohmann::json::parse(in);
}

}  // namespace

TEST_CASE("synth variation: same seed same bytes for any thread count, another seed differs") {
  auto root = test::scratch_dir("variation-determinism");
  auto a = opts(root + "/a", 0.3, 15), b = opts(root + "/b", 0.3, 15), c = opts(root + "/c", 0.3, 15);
  a.threads = 1;
  c.seed = 6;
  data::synthesize(a);
  data::synthesize(b);
  data::synthesize(c);
  CHECK(test::hash_tree(root + "/a") == test::hash_tree(root + "/b"));
  CHECK(test::hash_tree(root + "/a") != test::hash_tree(root + "/c"));
  // f_ij is keyed by (seed, i, j): identity 2's factors do not depend on N or E.
  auto d = opts(root + "/d", 0.3, 15, 2, 3);
  data::synthesize(d);
  auto ma = meta(root + "/a"), md = meta(root + "/d");
  CHECK(md["performers"][1]["intensity"][0] == ma["performers"][1]["intensity"][0]);
  CHECK(md["performers"][1]["intensity"][1] == ma["performers"][1]["intensity"][1]);
  CHECK(ma["arguments"]["intensity_jitter"] == 0.3);
  CHECK(ma["arguments"]["jaw_hinge_deg"] == 15.0);
  CHECK(ma["arguments"]["identity_modes"] == 100);
}

TEST_CASE("synth variation: --intensity-jitter 0 --jaw-hinge 0 is the recipe-only data, byte for byte") {
  auto root = test::scratch_dir("variation-off");
  auto o = opts(root + "/d", 0.0, 0.0);
  data::synthesize(o);
  // The recipe-only path, written out here: identity = neutral + all 100 modes, one shared source
  // per recipe, deformation transfer, nothing else.
  auto g = data::synthesis_geometry(test::kIct, kVertices);
  const auto& m = g.model;
  auto recipes = data::make_recipes(m, o.expressions - 1, o.seed);
  for (int i = 0; i < o.identities; ++i) {
    auto rng = data::DataRng::stream(o.seed, data::Stream::SynthIdentity, uint64_t(i));
    mesh::Mesh id{m.neutral.V, m.neutral.F, {}};
    for (auto& mode : m.identity) id.V += rng.normal() * mode;
    const std::string ref = root + "/ref.obj";
    mesh::write_mesh(ref, id);
    CHECK(bytes(ref) == bytes(shape(root + "/d", i, 0)));
    mesh::DeformationTransfer dt(id.V, m.neutral.F);
    for (size_t j = 0; j < recipes.size(); ++j) {
      auto src = mesh::source_gradients(m.neutral.V, m.neutral.V + data::recipe_offset(m, recipes[j]), m.neutral.F);
      mesh::write_mesh(ref, mesh::Mesh{dt.transfer(src), m.neutral.F, {}});
      CHECK_MESSAGE(bytes(ref) == bytes(shape(root + "/d", i, int(j + 1))), "identity ", i, " shape ", j + 1);
    }
  }
  // With the variation on, the neutrals (identity part, K = 100) are the same files.
  auto on = opts(root + "/on", 0.3, 15);
  data::synthesize(on);
  for (int i = 0; i < o.identities; ++i) CHECK(bytes(shape(root + "/on", i, 0)) == bytes(shape(root + "/d", i, 0)));
  CHECK(bytes(shape(root + "/on", 0, 2)) != bytes(shape(root + "/d", 0, 2)));
  // Fewer modes: a different identity, nearer the generic face.
  auto few = opts(root + "/few", 0.0, 0.0, 1, 1);
  few.identity_modes = 5;
  data::synthesize(few);
  auto v5 = mesh::read_mesh(shape(root + "/few", 0, 0)).V, v100 = mesh::read_mesh(shape(root + "/d", 0, 0)).V;
  CHECK((v5 - m.neutral.V).norm() < (v100 - m.neutral.V).norm());
  CHECK((v5 - v100).norm() > 0);
}

TEST_CASE("synth variation: with --intensity-jitter the same expression has each performer's intensity") {
  auto root = test::scratch_dir("variation-intensity");
  data::synthesize(opts(root + "/j0", 0.0, 0.0));
  data::synthesize(opts(root + "/j3", 0.3, 0.0));
  auto mt = meta(root + "/j3");
  const int j = 2;  // smile: no jawOpen, so only the intensity changes it
  std::vector<double> ratio, f;
  for (int i = 0; i < 3; ++i) {
    auto n = mesh::read_mesh(shape(root + "/j0", i, 0)).V;
    double d0 = (mesh::read_mesh(shape(root + "/j0", i, j)).V - n).norm();
    double d3 = (mesh::read_mesh(shape(root + "/j3", i, j)).V - n).norm();
    ratio.push_back(d3 / d0);
    f.push_back(mt["performers"][i]["intensity"][j - 1].get<double>());
    MESSAGE("identity " << i << ": displacement ratio " << ratio.back() << ", f = " << f.back());
    CHECK(f.back() >= 0.7);
    CHECK(f.back() <= 1.3);
    CHECK(mt["performers"][i]["jaw_deg"][j - 1] == 0.0);
    // Deformation transfer is linear in the source offsets up to the triangles' normals: the
    // displacement scales with f (measured: to 0.1 %).
    CHECK(std::abs(ratio.back() / f.back() - 1.0) < 0.005);
  }
  // Two identities' same expression differ in intensity by their factors' ratio.
  CHECK(std::abs(f[0] / f[1] - 1.0) > 0.02);
  CHECK(std::abs((ratio[0] / ratio[1]) / (f[0] / f[1]) - 1.0) < 0.01);
}

TEST_CASE("synth variation: the jaw's b = 1 vertices are a rigid rotation about the identity's hinge") {
  auto root = test::scratch_dir("variation-hinge");
  data::synthesize(opts(root + "/off", 0.3, 0.0));
  data::synthesize(opts(root + "/on", 0.3, 15.0));
  auto g = data::synthesis_geometry(test::kIct, kVertices);
  const Eigen::VectorXd& b = g.hinge.weight;
  int rigid = 0, fixed = 0;
  for (int v = 0; v < b.size(); ++v) {
    rigid += b[v] == 1.0;
    fixed += b[v] == 0.0;
  }
  MESSAGE(rigid << " of " << b.size() << " vertices rotate rigidly, " << fixed << " not at all");
  REQUIRE(rigid > 5);
  REQUIRE(fixed > b.size() / 2);
  auto mt = meta(root + "/on");
  for (int i = 0; i < 3; ++i) {
    const auto& p = mt["performers"][i];
    const double hy = p["hinge_mm"][0], hz = p["hinge_mm"][1];
    for (int j : {1, 2, 3}) {
      const double deg = p["jaw_deg"][j - 1], f = p["intensity"][j - 1];
      const double w = j == 1 ? 0.8 : j == 3 ? 0.4 : 0.0;  // jawOpen weight of the recipe
      CHECK(deg == doctest::Approx(f * w * 15.0).epsilon(1e-12));
      auto off = mesh::read_mesh(shape(root + "/off", i, j)).V, on = mesh::read_mesh(shape(root + "/on", i, j)).V;
      const double a = deg * 3.14159265358979323846 / 180.0, c = std::cos(a), s = std::sin(a);
      double worst = 0;
      for (int v = 0; v < b.size(); ++v) {
        if (b[v] == 0.0) {
          CHECK(on.row(v) == off.row(v));
          continue;
        }
        if (b[v] != 1.0) continue;
        const double y = off(v, 1) - hy, z = off(v, 2) - hz;
        Eigen::RowVector3d expect(off(v, 0), hy + c * y - s * z, hz + s * y + c * z);
        worst = std::max(worst, (on.row(v) - expect).norm() / std::hypot(y, z));
      }
      CHECK(worst < 1e-9);
      if (w > 0) {
        // The chin goes down and back: the jaw opens.
        CHECK((on - off).col(1).minCoeff() < -1.0);
      } else {
        CHECK(on == off);
      }
    }
    // The hinge is just in front of the ears at ear height: behind the eyes, below them.
    CHECK(hz < g.landmarks.eye_left.z() - 40.0);
    CHECK(hy < g.landmarks.eye_left.y());
    CHECK(hy > g.landmarks.mouth.y());
  }
}

TEST_CASE("synth variation: front_face.txt is the documented front-face mask") {
  auto root = test::scratch_dir("variation-front");
  data::synthesize(opts(root + "/d", 0.3, 15.0, 1, 1));
  std::ifstream in(root + "/d/front_face.txt");
  std::vector<int> file;
  for (int v; in >> v;) file.push_back(v);
  auto g = data::synthesis_geometry(test::kIct, kVertices);
  REQUIRE(!file.empty());
  CHECK(std::is_sorted(file.begin(), file.end()));
  CHECK(std::adjacent_find(file.begin(), file.end()) == file.end());
  CHECK(file.front() >= 0);
  CHECK(file.back() < g.model.neutral.V.rows());
  CHECK(file == g.front_face);
  CHECK(meta(root + "/d")["front_face"]["vertices"] == file.size());
  // The same rule at full resolution: the restriction through the kept vertices is the file.
  auto full = data::synthesis_geometry(test::kIct, 0);
  std::vector<int> mapped;
  for (size_t t = 0; t < g.kept.size(); ++t)
    if (std::binary_search(full.front_face.begin(), full.front_face.end(), g.kept[t])) mapped.push_back(int(t));
  CHECK(mapped == file);
  const mesh::Vertices& V = full.model.neutral.V;
  const double y_lo = V.col(1).minCoeff(), y_hi = V.col(1).maxCoeff(), x_max = V.col(0).cwiseAbs().maxCoeff();
  MESSAGE("front face: " << full.front_face.size() << " of " << V.rows() << " vertices, " << file.size() << " of "
                         << g.model.neutral.V.rows() << " at " << kVertices);
  CHECK(full.front_face.size() > size_t(V.rows()) / 2);
  CHECK(full.front_face.size() < size_t(V.rows()) * 8 / 10);
  for (int v : full.front_face) {
    CHECK(V(v, 1) > y_lo + 0.25 * (y_hi - y_lo));  // not the neck (the lowest quarter of the height)
    CHECK(V(v, 1) < y_hi - 0.05 * (y_hi - y_lo));  // not the top of the scalp
    CHECK(std::abs(V(v, 0)) < 0.9 * x_max);        // not the ears
    CHECK(V(v, 2) > full.hinge.point.z());         // in front of the jaw hinge, so of the ears
  }
  // The nose tip is in.
  CHECK(std::binary_search(full.front_face.begin(), full.front_face.end(), full.landmarks.nose_tip_vertex));
}

TEST_CASE("synth --identity-space dr: with one mode the identities' DR, not their positions, are collinear") {
  auto root = test::scratch_dir("variation-identity-space");
  auto p = opts(root + "/p", 0.0, 0, 3, 1), d = opts(root + "/d", 0.0, 0, 3, 1);
  p.identity_modes = d.identity_modes = 1;
  d.identity_space = "dr";
  data::synthesize(p);
  data::synthesize(d);
  data::SynthesisGeometry geo = data::synthesis_geometry(test::kIct, kVertices);
  const mesh::Vertices& n = geo.model.neutral.V;
  mesh::DrReference ref = mesh::make_dr_reference(n, geo.model.neutral.F);
  // |cos| of the angle between identities 0 and i's deviations from the neutral, in positions
  // (centroids removed: the DR decode keeps the reference centroid) and in DR.
  auto cosines = [&](const std::string& dir) {
    std::vector<Eigen::VectorXd> pos, dr;
    for (int i = 0; i < 3; ++i) {
      mesh::Vertices v = mesh::read_mesh(shape(dir, i, 0)).V;
      mesh::Vertices dv = v.rowwise() - v.colwise().mean();
      dv -= n.rowwise() - n.colwise().mean();
      pos.push_back(Eigen::Map<const Eigen::VectorXd>(dv.data(), dv.size()));
      mesh::Features g = mesh::dr_encode(ref, v);
      dr.push_back(Eigen::Map<const Eigen::VectorXd>(g.data(), g.size()));
    }
    auto c = [](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
      return std::abs(a.dot(b)) / (a.norm() * b.norm());
    };
    return std::pair<double, double>{std::min(c(pos[0], pos[1]), c(pos[0], pos[2])),
                                     std::min(c(dr[0], dr[1]), c(dr[0], dr[2]))};
  };
  auto [p_pos, p_dr] = cosines(root + "/p");
  auto [d_pos, d_dr] = cosines(root + "/d");
  MESSAGE("positions: cos pos " << p_pos << " dr " << p_dr << "; dr: cos pos " << d_pos << " dr " << d_dr);
  CHECK(p_pos > 1 - 1e-9);  // positions: exactly w_i * mode
  // dr: w_i * DR(mode), up to the decode's least-squares fit of a sum that is not exactly integrable;
  // far more collinear in DR than the position identities' DR (1 - cos 1.9e-4 against 1.7e-3 here).
  CHECK(1 - d_dr < 0.25 * (1 - p_dr));
  CHECK(1 - d_pos > 1e-6);
  CHECK(meta(root + "/d")["arguments"]["identity_space"] == "dr");
  CHECK(!meta(root + "/p")["arguments"].contains("identity_space"));
  auto bad = opts(root + "/bad", 0.0, 0, 1, 1);
  bad.identity_space = "vertices";
  CHECK_THROWS_AS(data::synthesize(bad), UsageError);
}
