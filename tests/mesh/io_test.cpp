// Mesh I/O (mesh/io.hpp), validation (mesh/validate.hpp) and topology (mesh/topology.hpp).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "autograd/base/error.hpp"
#include "ict_dir.hpp"
#include "mesh/io.hpp"
#include "mesh/topology.hpp"
#include "mesh/validate.hpp"

using namespace mg::mesh;

namespace {

std::string tmp(const std::string& name) { return "/tmp/meshgrad-io-" + std::to_string(::getpid()) + "-" + name; }

std::string write_text(const std::string& name, const std::string& text) {
  std::string p = tmp(name);
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

std::string read_error(const std::string& path) {
  try {
    read_mesh(path);
  } catch (const mg::Error& e) { return e.what(); }
  return "(no error)";
}

Mesh two_triangles() {
  Mesh m;
  m.V.resize(5, 3);
  m.V << 0.1, 0.2, 0.3, 1.0 / 3, 0, 0, 1, 1, 1e-17, 0, 1, 0, 9, 9, 9;  // vertex 4 isolated
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 0, 2, 3;
  return m;
}

}  // namespace

TEST_CASE("io: OBJ and OFF round-trip positions bit-exactly, keep vertex order and isolated vertices") {
  Mesh m = two_triangles();
  for (const char* ext : {"obj", "off", "OBJ"}) {
    std::string p = tmp(std::string("rt.") + ext);
    write_mesh(p, m);
    Mesh r = read_mesh(p);
    CHECK(r.V.rows() == 5);
    CHECK((r.V.array() == m.V.array()).all());
    CHECK(same_topology(r, m) == "");
    CHECK(r.C.rows() == 0);
    std::remove(p.c_str());
  }
}

TEST_CASE("io: PLY round-trips per-vertex colours (float32 positions)") {
  Mesh m = two_triangles();
  m.C.resize(5, 3);
  m.C << 255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30, 1, 2, 3;
  std::string p = tmp("rt.ply");
  write_mesh(p, m);
  Mesh r = read_mesh(p);
  CHECK(same_topology(r, m) == "");
  CHECK((r.C.array() == m.C.array()).all());
  CHECK((r.V - m.V).cwiseAbs().maxCoeff() < 1e-6);
  std::remove(p.c_str());
}

TEST_CASE("io: polygons are fan-triangulated in file order") {
  std::string p = write_text("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1/1 2/2 3/3 4/4\nf 2 5 3\n");
  Mesh m = read_mesh(p);
  REQUIRE(m.F.rows() == 3);
  CHECK(m.F.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(m.F.row(1) == Eigen::RowVector3i(0, 2, 3));
  CHECK(m.F.row(2) == Eigen::RowVector3i(1, 4, 2));
  std::string q = write_text("quad.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  CHECK(read_mesh(q).F.rows() == 2);
  std::remove(p.c_str());
  std::remove(q.c_str());
}

TEST_CASE("io: the ICT neutral reads with its documented topology") {
  Mesh m = read_mesh(mg::test::kNeutral);
  CHECK(m.V.rows() == 9409);
  CHECK(m.F.rows() == 18460);
  // First vertex and face as written in the file (1-based there).
  CHECK(m.V(1, 1) == -2.12388);
  CHECK(m.F.row(0) == Eigen::RowVector3i(873, 11, 870));
  TopologyReport t = topology_report(int(m.V.rows()), m.F);
  CHECK(t.manifold());
  CHECK(t.components == 1);
  CHECK(t.euler_characteristic() == -2);
  CHECK(t.misoriented_edges == 0);
  std::vector<size_t> lengths;
  for (auto& l : t.boundary_loops) lengths.push_back(l.size());
  std::sort(lengths.begin(), lengths.end());
  CHECK(lengths == std::vector<size_t>{42, 42, 74, 204});
}

TEST_CASE("io: bad files give an error naming the file and the first offending element") {
  // Truncated in the middle of a face line.
  std::ifstream in(mg::test::kNeutral);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  size_t cut = text.find("f ", text.size() / 2) + 5;
  std::string p = write_text("trunc.obj", text.substr(0, cut));
  CHECK(read_error(p).find(p + ": line ") == 0);
  CHECK(read_error(p).find("truncated file?") != std::string::npos);
  // Truncated in the middle of a vertex line.
  std::string p2 = write_text("trunc2.obj", "v 0 0 0\nv 1 0 0\nv 1 1");
  CHECK(read_error(p2).find(p2 + ": line 3: vertex 2 needs 3 coordinates") == 0);

  p = write_text("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 7\n");
  CHECK(read_error(p) == p + ": face 1 (vertices 0, 2, 6) refers to vertex 6, out of range [0, 3) (line 5)");
  p = write_text("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  CHECK(read_error(p).find("vertex 1 has a non-finite coordinate") != std::string::npos);
  p = write_text("degen.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 4 2\n");
  CHECK(read_error(p) == p + ": face 1 (vertices 0, 3, 1) has zero area (line 6)");
  p = write_text("repeat.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 1 3\n");
  CHECK(read_error(p).find("face 1 (vertices 0, 0, 2) has zero area") != std::string::npos);
  p = write_text("nonman.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n");
  CHECK(read_error(p).find("edge (0, 1) is shared by 3 faces (0, 1, 2): non-manifold (line 8)") != std::string::npos);
  p = write_text("orient.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nf 1 2 3\nf 1 2 4\n");
  CHECK(read_error(p).find("both use the directed edge 0 -> 1") != std::string::npos);
  p = write_text("nofaces.obj", "v 0 0 0\nv 1 0 0\n");
  CHECK(read_error(p) == p + ": no faces (2 vertices)");
  p = write_text("garbage.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n");
  CHECK(read_error(p).find(p + ": ") == 0);
  CHECK(read_error(tmp("missing.obj")).find(tmp("missing.obj") + ": cannot open") == 0);
  CHECK(read_error(tmp("mesh.stl")).find("unknown mesh format '.stl'") != std::string::npos);
  // A PLY whose third face OpenMesh cannot add: the count check catches OpenMesh's silent repair.
  p = write_text("nonman.ply", "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                               "property float z\nelement face 3\nproperty list uchar int vertex_indices\nend_header\n"
                               "0 0 0\n1 0 0\n0 1 0\n0 -1 0\n0 0 1\n3 0 1 2\n3 1 0 3\n3 0 1 4\n");
  CHECK(read_error(p).find("face 2 is non-manifold or inconsistently oriented") != std::string::npos);
}

TEST_CASE("io: same_topology reports the first difference") {
  Mesh a = two_triangles(), b = a;
  CHECK(same_topology(a, b) == "");
  b.F(1, 2) = 4;
  CHECK(same_topology(a, b) == "face 1: (0, 2, 3) vs (0, 2, 4)");
  b.V.conservativeResize(4, 3);
  CHECK(same_topology(a, b) == "vertex count 5 vs 4");
  CHECK_THROWS_WITH_AS(require_same_topology(a, "A.obj", b, "B.obj"),
                       "A.obj and B.obj have different topology: vertex count 5 vs 4", mg::Error);
}
