// The COMA reader (subject/sequence/frame.ply) on a small generated folder, and prepare on it.
#include <doctest/doctest.h>

#include "data_test_util.hpp"
#include "autograd/base/error.hpp"
#include "models/data/dataset_coma.hpp"
#include "models/data/loader.hpp"
#include "models/data/prepare.hpp"

using namespace mg;

namespace {
// 4 subjects × sequences {"bareteeth", "high_smile"} × 3 frames, PLY via write_mesh.
void write_coma(const std::string& root) {
  const char* seqs[] = {"high_smile", "bareteeth"};
  for (int s = 0; s < 4; ++s)
    for (int q = 0; q < 2; ++q)
      for (int f = 0; f < 3; ++f) {
        std::string dir = root + "/FaceTalk_" + std::to_string(170725 + s) + "/" + seqs[q];
        test::fs::create_directories(dir);
        char name[32];
        std::snprintf(name, sizeof name, "%s.%06d.ply", seqs[q], f + 1);
        // Frame 1 is close to the subject's rest shape; later frames move further.
        mesh::write_mesh(dir + "/" + name, test::grid_mesh(7, 0.4 * s, 0.3 * q * f, 0.1 * f));
      }
}
}  // namespace

TEST_CASE("coma reader: subjects, sequence labels, default and chosen neutral frames") {
  auto root = test::scratch_dir("coma");
  write_coma(root);
  auto d = data::read_coma(root);
  CHECK(d.layout == "coma");
  CHECK(d.identities.size() == 4);
  CHECK(d.identities[0] == "FaceTalk_170725");
  CHECK(d.expressions == std::vector<std::string>{"bareteeth", "high_smile"});
  CHECK(d.items.size() == 24);
  // Default neutral: first frame (sorted) of the first sequence (sorted): bareteeth.000001.
  CHECK(d.items[size_t(d.identity_mesh[1])].file == "FaceTalk_170726/bareteeth/bareteeth.000001.ply");
  CHECK(d.items[5].expression == 1);  // item 5 is subject 0's high_smile frame 3
  CHECK((d.V[5] - test::grid_mesh(7, 0.0, 0.0, 0.2).V).cwiseAbs().maxCoeff() < 1e-5);  // PLY is float32

  data::ComaOptions c;
  c.neutral["FaceTalk_170727"] = "high_smile/high_smile.000001";
  c.frame_step = 2;  // frames 1 and 3 of each sequence (and the neutral)
  auto e = data::read_coma(root, c);
  CHECK(e.items.size() == 16);
  CHECK(e.items[size_t(e.identity_mesh[2])].file == "FaceTalk_170727/high_smile/high_smile.000001.ply");

  c.neutral = {{"FaceTalk_170727", "high_smile/nope"}};
  CHECK_THROWS_WITH_AS(data::read_coma(root, c), doctest::Contains("high_smile/nope.ply"), mg::UsageError);
  c.neutral = {{"nobody", "x/y"}};
  CHECK_THROWS_WITH_AS(data::read_coma(root, c), doctest::Contains("nobody"), mg::UsageError);
  test::write_text(root + "/FaceTalk_170728/bareteeth/bareteeth.000002.ply", "ply\nformat ascii 1.0\nbroken");
  CHECK_THROWS_WITH_AS(data::read_coma(root), doctest::Contains("FaceTalk_170728/bareteeth/bareteeth.000002.ply"),
                       mg::Error);
  // A subject without a sequence the others have is refused (before any frame is read).
  test::fs::remove_all(root + "/FaceTalk_170726/high_smile");
  CHECK_THROWS_WITH_AS(data::read_coma(root), doctest::Contains("FaceTalk_170726/high_smile: missing sequence"),
                       mg::Error);
}

TEST_CASE("prepare on coma: identity meshes, residual expression targets, split by subject") {
  auto root = test::scratch_dir("coma-prepare");
  write_coma(root + "/d");
  data::PrepareOptions o;
  o.data = root + "/d";
  o.layout = "coma";
  o.out = root + "/prep";
  o.test_identities = 1;
  o.augment = 3;
  o.quiet = true;
  data::prepare(o);
  auto p = data::PreparedData::open(o.out);
  CHECK(p.layout() == "coma");
  CHECK(p.identities() == 4);
  CHECK(p.test_identities() == std::vector<int>{3});
  CHECK(p.expression_targets() == p.meshes());
  const size_t row = size_t(p.vertices()) * 9;
  for (int k = 0; k < p.meshes(); ++k) {
    // G_exp = Ḡ + (G − G_id): the neutral frame's target is the mean face itself.
    for (size_t x = 0; x < row; ++x)
      REQUIRE(p.G_exp(k)[x] == doctest::Approx(p.G_mean()[x] + (p.G(k)[x] - p.G_id(k)[x])).epsilon(1e-6));
  }
  int neutral = p.identity_mesh(2);
  CHECK(p.mesh_identity(neutral) == 2);
  double max_abs = 0;
  for (size_t x = 0; x < row; ++x) max_abs = std::max(max_abs, double(std::abs(p.G_exp(neutral)[x] - p.G_mean()[x])));
  CHECK(max_abs == 0.0);
  CHECK(p.exp_mesh(neutral).isApprox(p.reference(), 1e-6));
}
