// The optional front-face mask: DATA/front_face.txt -> PREP/front_face.npy (sorted, deduplicated,
// mapped through a decimation), read back by the loader, and refused with the file's name when bad.
#include <doctest/doctest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "autograd/base/error.hpp"
#include "data_test_util.hpp"
#include "models/data/loader.hpp"
#include "models/data/prepare.hpp"

using namespace mg;

namespace {

data::PrepareOptions prep_options(const std::string& data, const std::string& out, int vertices = 0) {
  data::PrepareOptions o;
  o.data = data;
  o.out = out;
  o.layout = "fwh";
  o.test_identities = 2;
  o.vertices = vertices;
  o.threads = 1;
  o.quiet = true;
  return o;
}

std::string prepare_error(const std::string& data, const std::string& out) {
  try {
    data::prepare(prep_options(data, out));
  } catch (const mg::Error& e) { return e.what(); }
  return "";
}

}  // namespace

TEST_CASE("front face: prepare copies front_face.txt (any order, CRLF) into PREP, the loader reads it") {
  auto root = test::scratch_dir("front-face");
  test::write_grid_fwh(root + "/d", 6, 3);  // 7 x 7 grid meshes, 49 vertices
  data::prepare(prep_options(root + "/d", root + "/none"));
  CHECK(data::PreparedData::open(root + "/none").front_face().empty());  // no file: no mask

  std::ofstream(root + "/d/front_face.txt") << "20\r\n3\r\n7\r\n3\r\n\r\n48\r\n";  // unsorted, a duplicate
  data::prepare(prep_options(root + "/d", root + "/ff"));
  const auto p = data::PreparedData::open(root + "/ff");
  CHECK(p.front_face() == std::vector<int>{3, 7, 20, 48});
  std::ifstream in(root + "/ff/manifest.json");
  const auto manifest = nlohmann::json::parse(in);
  CHECK(manifest["arrays"]["front_face"]["shape"] == nlohmann::json::array({4}));
  CHECK(manifest["front_face"]["listed"] == 4);

  // Decimated on reading (prepare's smallest --vertices is 100, so a finer grid): the indices are
  // mapped to the kept vertices, removed ones dropped.
  auto root2 = test::scratch_dir("front-face-dec");
  test::write_grid_fwh(root2 + "/d", 6, 3, 15);  // 15 x 15 = 225 vertices
  {
    std::ofstream f(root2 + "/d/front_face.txt");
    for (int v = 0; v < 225; v += 2) f << v << "\n";
  }
  data::prepare(prep_options(root2 + "/d", root2 + "/ff", 120));
  const auto q = data::PreparedData::open(root2 + "/ff");
  std::ifstream in2(root2 + "/ff/manifest.json");
  const auto m2 = nlohmann::json::parse(in2);
  const std::vector<int> kept = m2["decimation"]["kept_vertices"];
  REQUIRE(int(kept.size()) == q.vertices());
  std::vector<int> want;
  for (int n = 0; n < int(kept.size()); ++n)
    if (kept[size_t(n)] % 2 == 0) want.push_back(n);
  CHECK(q.front_face() == want);
}

TEST_CASE("front face: a bad front_face.txt or front_face.npy is an error naming the file") {
  auto root = test::scratch_dir("front-face-bad");
  test::write_grid_fwh(root + "/d", 6, 3);
  std::ofstream(root + "/d/front_face.txt") << "1\n2\n49\n";
  CHECK(prepare_error(root + "/d", root + "/p").find("front_face.txt: line 3: vertex 49 is out of range [0, 49)") !=
        std::string::npos);
  std::ofstream(root + "/d/front_face.txt") << "1\nnose\n";
  CHECK(prepare_error(root + "/d", root + "/p").find("front_face.txt: line 2 is not a vertex index") !=
        std::string::npos);
  std::ofstream(root + "/d/front_face.txt") << "1\n1\n2\n";
  CHECK(prepare_error(root + "/d", root + "/p").find("at least 3") != std::string::npos);

  // A PREP whose front_face.npy is not ascending.
  std::ofstream(root + "/d/front_face.txt") << "1\n2\n3\n";
  data::prepare(prep_options(root + "/d", root + "/p"));
  const int32_t bad[3] = {1, 3, 2};
  std::fstream f(root + "/p/front_face.npy", std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(-12, std::ios::end);
  f.write(reinterpret_cast<const char*>(bad), 12);
  f.close();
  try {
    data::PreparedData::open(root + "/p");
    FAIL("a descending front_face.npy was accepted");
  } catch (const mg::Error& e) {
    CHECK(std::string(e.what()).find("front_face.npy: not strictly ascending at entry 2") != std::string::npos);
  }
}
