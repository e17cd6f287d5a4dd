// meshgrad dr encode/decode, mesh info and mesh sampling, run as the binary (MESHGRAD_CLI).
#include <doctest/doctest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include "autograd/base/npy.hpp"
#include "mesh/io.hpp"
#include "mesh/sampling.hpp"

namespace {

struct Output {
  int code;
  std::string out;
};

Output cli_output(const std::string& args) {
  std::string cmd = std::string(MESHGRAD_CLI) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  REQUIRE(p);
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

const std::string kRef = MESHGRAD_SOURCE_DIR "/data/ict-face/neutral.obj";

std::string tmp(const std::string& name) { return "/tmp/meshgrad-drcli-" + std::to_string(::getpid()) + "-" + name; }

}  // namespace

// Expression 26 (jaw open) is one the plain least-squares decode (--iterations 0) cannot bring within
// the bound (2.5e-4); the default refined decode does.
TEST_CASE("cli dr: encode then decode an ICT expression round-trips within 1e-4 x diameter") {
  using namespace mg::mesh;
  Mesh ref = read_mesh(kRef);
  auto expr = mg::read_npy<float>(MESHGRAD_SOURCE_DIR "/data/ict-face/expression.npy");
  Mesh m = ref;
  for (Eigen::Index i = 0; i < m.V.size(); ++i) m.V.data()[i] += expr.data[size_t(26 * m.V.size() + i)];
  std::string mesh = tmp("m.obj"), dr = tmp("m.npy"), back = tmp("back.obj");
  write_mesh(mesh, m);
  Output e = cli_output("dr encode --ref " + kRef + " --mesh " + mesh + " --out " + dr);
  REQUIRE_MESSAGE(e.code == 0, e.out);
  auto f = mg::read_npy<double>(dr);
  CHECK(f.shape == std::vector<int64_t>{9409, 9});
  double diam = (ref.V.colwise().maxCoeff() - ref.V.colwise().minCoeff()).norm();
  for (const char* iters : {"", " --iterations 0"}) {
    Output d = cli_output("dr decode --ref " + kRef + " --dr " + dr + " --out " + back + iters);
    REQUIRE_MESSAGE(d.code == 0, d.out);
    Mesh b = read_mesh(back);
    CHECK(b.F == ref.F);
    Eigen::RowVector3d t = m.V.colwise().mean() - b.V.colwise().mean();
    double err = ((b.V.rowwise() + t) - m.V).rowwise().norm().mean() / diam;
    MESSAGE("CLI round trip" << std::string(iters) << ": E_avd / diameter = " << err);
    if (*iters) CHECK(err > 1e-4);
    else CHECK(err < 1e-4);
  }
  for (auto& p : {mesh, dr, back}) std::remove(p.c_str());
}

TEST_CASE("cli dr: --iterations out of range or not an integer exits 2, encode does not take it") {
  const std::string base = "dr decode --ref " + kRef + " --dr " + tmp("none.npy") + " --out " + tmp("b.obj");
  for (const char* bad : {"-1", "101", "two", "1.5", ""}) {
    Output r = cli_output(base + " --iterations " + bad);
    CHECK_MESSAGE(r.code == 2, "--iterations '", bad, "': ", r.out);
  }
  CHECK(cli_output(base + " --iterations -1").out.find("--iterations -1 is out of range (expected 0..100)") !=
        std::string::npos);
  CHECK(cli_output("dr encode --ref " + kRef + " --mesh m.obj --out x.npy --iterations 2").code == 2);
  CHECK(cli_output("dr --help").out.find("--iterations N") != std::string::npos);
}

TEST_CASE("cli dr: topology mismatch exits 1 naming both files, usage errors exit 2") {
  std::string other = tmp("tri.obj");
  FILE* f = std::fopen(other.c_str(), "w");
  std::fputs("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", f);
  std::fclose(f);
  Output r = cli_output("dr encode --ref " + kRef + " --mesh " + other + " --out " + tmp("x.npy"));
  CHECK(r.code == 1);
  CHECK(r.out.find("have different topology: vertex count 9409 vs 3") != std::string::npos);
  CHECK(r.out.find(other) != std::string::npos);
  CHECK(cli_output("dr encode --ref " + kRef + " --out x.npy").code == 2);
  CHECK(cli_output("dr transcode --ref " + kRef).code == 2);
  CHECK(cli_output("dr decode --ref " + kRef + " --dr a.npy --out b.obj --bogus").code == 2);
  Output missing = cli_output("dr decode --ref " + kRef + " --dr " + tmp("none.npy") + " --out " + tmp("b.obj"));
  CHECK(missing.code == 1);
  CHECK(missing.out.find("none.npy: cannot open") != std::string::npos);
  std::remove(other.c_str());
}

TEST_CASE("cli mesh info: counts, boundary loops and manifoldness of the ICT neutral") {
  Output r = cli_output("mesh info " + kRef);
  REQUIRE_MESSAGE(r.code == 0, r.out);
  CHECK(r.out.find("vertices        9409") != std::string::npos);
  CHECK(r.out.find("faces           18460") != std::string::npos);
  CHECK(r.out.find("boundary loops  4") != std::string::npos);
  CHECK(r.out.find("manifold        yes") != std::string::npos);
  CHECK(r.out.find("euler           -2") != std::string::npos);
  CHECK(cli_output("mesh info").code == 2);
  CHECK(cli_output("mesh info " + tmp("nope.obj")).code == 1);
}

TEST_CASE("cli mesh sampling: the ICT face's hierarchy, its file, and what each level keeps of a mesh") {
  const std::string h = tmp("hierarchy.safetensors");
  Output r = cli_output("mesh sampling " + kRef + " --levels 2 --out " + h + " " + kRef);
  REQUIRE_MESSAGE(r.code == 0, r.out);
  CHECK(r.out.find("    1      2353") != std::string::npos);  // ceil(9409 / 4)
  CHECK(r.out.find("    2       589") != std::string::npos);
  CHECK(mg::mesh::load_hierarchy(h).levels.size() == 3);
  // The reference's own offsets are zero: the round trip keeps them exactly; its positions it does not.
  CHECK(r.out.find("offsets    1: 0  2: 0") != std::string::npos);
  CHECK(r.out.find("positions  1: 0  2: 0") == std::string::npos);
  CHECK(cli_output("mesh sampling " + kRef + " --factor 1").code == 2);
  CHECK(cli_output("mesh sampling").code == 2);
  const std::string small = tmp("small.obj");
  mg::mesh::Mesh m = mg::mesh::read_mesh(kRef);
  m.F = m.F.topRows(m.F.rows() - 1).eval();
  mg::mesh::write_mesh(small, m);
  Output bad = cli_output("mesh sampling " + kRef + " --levels 1 " + small);
  CHECK(bad.code == 1);
  CHECK(bad.out.find(small) != std::string::npos);
  std::remove(h.c_str());
  std::remove(small.c_str());
}
