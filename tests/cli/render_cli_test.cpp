// meshgrad render: end to end through the binary (exit codes 0 / 1 / 2, PNG size, field checks).
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "autograd/base/npy.hpp"

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#endif
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace {

struct Scratch {
  std::string dir;
  Scratch() {
    const char* tmp = std::getenv("TMPDIR");
    std::string tmpl = std::string(tmp ? tmp : "/tmp") + "/meshgrad-render-cli-XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    REQUIRE(::mkdtemp(buf.data()) != nullptr);
    dir = buf.data();
  }
  ~Scratch() { std::system(("rm -rf '" + dir + "'").c_str()); }
  std::string path(const std::string& name) const { return dir + "/" + name; }
};

struct Result {
  int code;
  std::string err;
};

Result run(const Scratch& s, const std::string& args) {
  std::string err = s.path("stderr.txt");
  int status = std::system((std::string(MESHGRAD_CLI) + " render " + args + " > /dev/null 2> '" + err + "'").c_str());
  std::ifstream f(err);
  std::stringstream ss;
  ss << f.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

// A closed square pyramid (consistently oriented), small enough to write inline.
std::string write_pyramid(const Scratch& s) {
  std::string p = s.path("pyramid.obj");
  std::ofstream f(p);
  f << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 0.7\n"
       "f 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\nf 1 3 2\nf 1 4 3\n";
  return p;
}

}  // namespace

TEST_CASE("render cli: writes a PNG of the requested size, with and without a field") {
  Scratch s;
  std::string obj = write_pyramid(s);
  Result r = run(s, "'" + obj + "' --out '" + s.path("a.png") + "' --size 120x80 --view three-quarter");
  INFO(r.err);
  REQUIRE(r.code == 0);
  int w = 0, h = 0, c = 0;
  unsigned char* px = stbi_load(s.path("a.png").c_str(), &w, &h, &c, 3);
  REQUIRE(px != nullptr);
  CHECK(w == 120);
  CHECK(h == 80);
  int drawn = 0;
  for (int i = 0; i < w * h; ++i) drawn += !(px[3 * i] == 255 && px[3 * i + 1] == 255 && px[3 * i + 2] == 255);
  stbi_image_free(px);
  CHECK(drawn > w * h / 10);

  double field[5] = {0, 1, 2, 3, 4};
  mg::write_npy(s.path("f.npy"), {5}, field);
  r = run(s, "'" + obj + "' --out '" + s.path("b.png") + "' --field '" + s.path("f.npy") + "' --units mm --range 0,5");
  REQUIRE(r.code == 0);
  px = stbi_load(s.path("b.png").c_str(), &w, &h, &c, 3);
  REQUIRE(px != nullptr);
  CHECK(w == 512);
  CHECK(h == 512);
  stbi_image_free(px);
}

TEST_CASE("render cli: a bad path exits 1 naming the file, a bad option exits 2") {
  Scratch s;
  Result r = run(s, "'" + s.path("missing.obj") + "' --out '" + s.path("x.png") + "'");
  CHECK(r.code == 1);
  CHECK(r.err.find("missing.obj") != std::string::npos);

  std::string obj = write_pyramid(s);
  double field[3] = {0, 1, 2};  // 3 values for 5 vertices
  mg::write_npy(s.path("short.npy"), {3}, field);
  r = run(s, "'" + obj + "' --out '" + s.path("x.png") + "' --field '" + s.path("short.npy") + "'");
  CHECK(r.code == 1);
  CHECK(r.err.find("short.npy") != std::string::npos);
  r = run(s, "'" + obj + "' --out '" + s.path("no-such-dir/x.png") + "'");
  CHECK(r.code == 1);
  CHECK(r.err.find("no-such-dir/x.png") != std::string::npos);

  CHECK(run(s, "'" + obj + "' --out '" + s.path("x.png") + "' --bogus").code == 2);
  CHECK(run(s, "'" + obj + "' --out '" + s.path("x.png") + "' --size 100").code == 2);
  CHECK(run(s, "'" + obj + "' --out '" + s.path("x.png") + "' --view top").code == 2);
  CHECK(run(s, "'" + obj + "' --out '" + s.path("x.png") + "' --range 3,1").code == 2);
  CHECK(run(s, "'" + obj + "'").code == 2);  // no --out
  std::FILE* f = std::fopen(s.path("x.png").c_str(), "rb");
  CHECK(f == nullptr);  // nothing was written by the failed calls
  if (f) std::fclose(f);
}
