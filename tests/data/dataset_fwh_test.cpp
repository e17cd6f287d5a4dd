// The FaceWareHouse reader on synthetic folders, including broken ones; prepare's all-or-nothing output.
#include <doctest/doctest.h>

#include "data_test_util.hpp"
#include "autograd/base/error.hpp"
#include "models/data/dataset_fwh.hpp"
#include "models/data/prepare.hpp"

using namespace mg;

namespace {
std::string error_of(const std::string& root) {
  try {
    data::read_fwh(root);
  } catch (const mg::Error& e) { return e.what(); }
  return "";
}
bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
}  // namespace

TEST_CASE("fwh reader: discovers N and E in Tester order and keeps the grid") {
  auto root = test::scratch_dir("fwh-ok");
  test::write_grid_fwh(root, 11, 3);  // Tester_10 and Tester_11 must come after Tester_9
  auto d = data::read_fwh(root);
  CHECK(d.identities.size() == 11);
  CHECK(d.identities[9] == "Tester_10");
  CHECK(d.expressions == std::vector<std::string>{"shape_0", "shape_1", "shape_2"});
  CHECK(d.items.size() == 33);
  CHECK(d.items[31].file == "Tester_11/Blendshape/shape_1.obj");
  CHECK(d.identity_mesh[10] == 30);
  CHECK((d.V[31] - test::grid_mesh(7, 3.0, 0.2, 0.05 * 11).V).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("fwh reader: a missing shape file, a corrupt OBJ, a different vertex count -> errors naming the file") {
  auto root = test::scratch_dir("fwh-bad");
  test::write_grid_fwh(root + "/missing", 3, 3);
  test::fs::remove(root + "/missing/Tester_2/Blendshape/shape_1.obj");
  auto e = error_of(root + "/missing");
  MESSAGE(e);
  CHECK(contains(e, "Tester_2/Blendshape/shape_1.obj"));
  CHECK(contains(e, "missing"));

  test::write_grid_fwh(root + "/corrupt", 3, 3);
  test::write_text(root + "/corrupt/Tester_3/Blendshape/shape_2.obj", "v 0 0 0\nv 1 0 0\nv oops 1 0\nf 1 2 3\n");
  e = error_of(root + "/corrupt");
  MESSAGE(e);
  CHECK(contains(e, "Tester_3/Blendshape/shape_2.obj"));

  test::write_grid_fwh(root + "/count", 3, 3);
  mesh::write_mesh(root + "/count/Tester_2/Blendshape/shape_0.obj", test::grid_mesh(6));
  e = error_of(root + "/count");
  MESSAGE(e);
  CHECK(contains(e, "Tester_1/Blendshape/shape_0.obj"));
  CHECK(contains(e, "Tester_2/Blendshape/shape_0.obj"));

  CHECK(contains(error_of(root + "/nowhere"), "nowhere"));
}

TEST_CASE("prepare writes nothing under PREP when it fails part-way, and keeps an earlier PREP") {
  auto root = test::scratch_dir("fwh-atomic");
  test::write_grid_fwh(root + "/d", 5, 2);
  test::write_text(root + "/d/Tester_5/Blendshape/shape_1.obj", "this is not an obj file\n");
  data::PrepareOptions o;
  o.data = root + "/d";
  o.out = root + "/prep";
  o.test_identities = 2;
  o.quiet = true;
  CHECK_THROWS_AS(data::prepare(o), mg::Error);
  CHECK(!test::fs::exists(o.out));
  for (auto& e : test::fs::directory_iterator(root)) CHECK(e.path().filename().string().rfind("prep", 0) != 0);

  test::write_grid_fwh(root + "/d", 5, 2);  // repaired: a good PREP appears
  data::prepare(o);
  REQUIRE(test::fs::exists(o.out + "/manifest.json"));
  auto before = test::hash_tree(o.out);
  test::write_text(root + "/d/Tester_4/Blendshape/shape_0.obj", "v 1 2\n");  // broken again
  CHECK_THROWS_AS(data::prepare(o), mg::Error);
  CHECK(test::hash_tree(o.out) == before);
}

TEST_CASE("the split of the paper: the last 10 % of identities, at least 2, K overrides") {
  CHECK(data::test_split(150) ==
        std::vector<int>{135, 136, 137, 138, 139, 140, 141, 142, 143, 144, 145, 146, 147, 148, 149});
  CHECK(data::test_split(12) == std::vector<int>{10, 11});
  CHECK(data::test_split(12, 3) == std::vector<int>{9, 10, 11});
  CHECK_THROWS_AS(data::test_split(5, 4), mg::UsageError);  // fewer than 2 training identities
  CHECK_THROWS_AS(data::test_split(3), mg::UsageError);
}
