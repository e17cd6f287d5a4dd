// Regressions found by fuzzing the mesh reader (tests/fuzz/fuzz_mesh.cpp), inputs embedded. Each read
// runs in a child process with an alarm, so a reader that hangs fails this test in seconds instead
// of stalling the suite.
#include <doctest/doctest.h>

#include <csignal>
#include <cstdio>
#include <fstream>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "autograd/base/error.hpp"
#include "mesh/io.hpp"

#if defined(__SANITIZE_ADDRESS__)
// ASan reserves terabytes of address space for its shadow memory, so under an address-space limit
// the child dies at once ("Failed to mmap"). Under ASan the limit is on each allocation instead:
// one above 1 GB is an ASan report and a crashed child, as bad_alloc is without ASan.
extern "C" const char* __asan_default_options() { return "max_allocation_size_mb=1024"; }
#endif

namespace {

std::string from_hex(const std::string& hex) {
  std::string out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) out += char(std::stoi(hex.substr(i, 2), nullptr, 16));
  return out;
}

struct Outcome {
  bool finished = false;  // false: killed by the alarm (a hang) or crashed
  std::string error;      // the mg::Error message; empty when the mesh was accepted
};

// read_mesh(path) in a child with a 10 s alarm and a 1 GB address-space limit (a reader that
// allocates what a damaged header asks for dies of bad_alloc there); the message comes back through a pipe.
Outcome read_in_child(const std::string& path) {
  int fd[2];
  REQUIRE(::pipe(fd) == 0);
  pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::close(fd[0]);
    ::alarm(10);
#if !defined(__SANITIZE_ADDRESS__)
    struct rlimit lim {};
    lim.rlim_cur = lim.rlim_max = rlim_t(1) << 30;
    ::setrlimit(RLIMIT_AS, &lim);
#endif
    std::string m;
    int code = 0;
    try {
      mg::mesh::read_mesh(path);
    } catch (const mg::Error& e) { m = e.what(); } catch (...) {
      code = 3;
    }
    if (!m.empty() && ::write(fd[1], m.data(), m.size()) < 0) code = 4;
    ::_exit(code);
  }
  ::close(fd[1]);
  Outcome o;
  char buf[4096];
  ssize_t n;
  while ((n = ::read(fd[0], buf, sizeof buf)) > 0) o.error.append(buf, size_t(n));
  ::close(fd[0]);
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  o.finished = WIFEXITED(status) && WEXITSTATUS(status) == 0;
  return o;
}

struct TmpFile {
  std::string path;
  TmpFile(const std::string& name, const std::string& bytes)
      : path("/tmp/meshgrad-io-regress-" + std::to_string(::getpid()) + "-" + name) {
    std::ofstream(path, std::ios::binary) << bytes;
  }
  ~TmpFile() { std::remove(path.c_str()); }
};

}  // namespace

// fuzz_mesh timeout-eaac027e: a binary PLY whose "end_header" is damaged ("!nd_header"): OpenMesh's
// PLY header parser never returns. The reader must stop at its own header check (an unknown keyword).
TEST_CASE("mesh: io regression: a PLY header without end_header is refused, not an endless loop") {
  TmpFile f("no-end-header.ply",
            from_hex("706c790a666f726d61742062696e6172795f6c6974746c655f656e6469616e20312e300a656c656d656e742076657274"
                     "657820340a70726f706572747920666c6f617420780a70726f706572747920666c6f617420790a70726f706572747920"
                     "666c6f6174207a0a70726f7065727479207563686172207265640a70726f706572747920756368617220677265656e0a"
                     "70726f706572747920756368617220626c75650a656c656d656e74206661636520340a70726f7065727479206c697374"
                     "20756368617220696e74207665727465785f696e64696365730a216e645f6865616465720a0000000000000000000000"
                     "00c864320000803f0000000000000000c86432000000000000803f00000000c8643200000000000000000000803fc864"
                     "320300000000020000000100000003000000000100000003000000030100000002000000030000000300000000030000"
                     "0002000000"));
  Outcome o = read_in_child(f.path);
  REQUIRE_MESSAGE(o.finished, "read_mesh hung or crashed on a PLY without end_header");
  CHECK(o.error.find(f.path) != std::string::npos);
  CHECK(o.error.find("PLY header line 12: unknown keyword '!nd_header'") != std::string::npos);
}

// fuzz_mesh timeout-140a7f89: the header ends with "end_header#": OpenMesh reads tokens and never sees
// "end_header", so it loops as above; only the exact end_header line counts.
TEST_CASE("mesh: io regression: a PLY header ending in 'end_header#' is refused, not an endless loop") {
  TmpFile f("end-header-hash.ply",
            from_hex("706c790a666f726d61742062696e6172795f6c6974746c655f656e6469616e20312e300a656c656d656e742076657274"
                     "657820340a70726f706572747920666c6f617420780a70726f706572747920666c6f617420790a70726f706572747920"
                     "666c6f6174207a0a70726f7065727479207563686172207265640a70726f706572747920756368617220677265656e0a"
                     "70726f706572747920756368617220626c75650a656c656d656e74206661636520340a70726f7065727479206c697374"
                     "20756368617220696e74207665727465785f696e64696365730a656e645f686561646572230000000000000000000000"
                     "00c864320000803f0000000000000000c86432000000000000803f00000000c8643200000000000000000000803fc864"
                     "320300000000020001030000000000000000000100000003000000030100000002000000030000000300000000030000"
                     "0002000000"));
  Outcome o = read_in_child(f.path);
  REQUIRE_MESSAGE(o.finished, "read_mesh hung or crashed on a PLY ending in 'end_header#'");
  CHECK(o.error.find(f.path) != std::string::npos);
  CHECK(o.error.find("PLY header has no end_header line") != std::string::npos);
}

TEST_CASE("mesh: io regression: PLY counts larger than the file can hold are refused before OpenMesh reserves them") {
  const std::string head =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  TmpFile f("huge-count.ply", head + std::string(64, '\0'));
  Outcome o = read_in_child(f.path);
  REQUIRE(o.finished);
  CHECK(o.error.find(f.path) != std::string::npos);
  CHECK(o.error.find("'element vertex 2000000000' (line 3) needs at least 24000000000 bytes (12 per vertex, "
                     "binary_little_endian)") != std::string::npos);
  TmpFile g("too-big-count.ply", "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nend_header\n");
  o = read_in_child(g.path);
  REQUIRE(o.finished);
  CHECK(o.error.find("line 3: element vertex: count 4000000000 is not an integer in [0, 2147483647]") !=
        std::string::npos);
}

// fuzz_mesh oom-c5b6939b, kept as tests/data/bad/fuzz_oom_header.ply (written by make_bad.py):
// "element vertex <80 bytes of 0x19>4" then a second "element vertex 4"; OpenMesh's can_u_read grew
// its element list past 1 GB.
TEST_CASE("mesh: io regression: a PLY element count that is not a number is refused, not allocated") {
  const std::string path = std::string(MESHGRAD_SOURCE_DIR) + "/tests/data/bad/fuzz_oom_header.ply";
  Outcome o = read_in_child(path);
  REQUIRE_MESSAGE(o.finished, "read_mesh crashed (bad_alloc under the 1 GB limit?) on a garbage element count");
  CHECK(o.error.find(path) != std::string::npos);
  CHECK(o.error.find("PLY header line 3: element vertex: count '") != std::string::npos);
  CHECK(o.error.find("is not an integer in [0, 2147483647]") != std::string::npos);
}

// Our header check is strict where OpenMesh's token stream would go astray; every refusal names
// the line and what was expected.
TEST_CASE("mesh: io regression: the PLY header check names the line and what was expected") {
  const std::string fmt = "ply\nformat ascii 1.0\n";
  const std::string vtx = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string face = "element face 1\nproperty list uchar int vertex_indices\n";
  const std::string data = "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const std::pair<std::string, std::string> cases[] = {
      {fmt + vtx + face + data, ""},  // the valid file the others damage
      {fmt + vtx + "element vertex 3\n" + face + data, "line 7: element 'vertex' declared twice (first on line 3)"},
      {fmt + vtx + "property float end_header\n" + face + data,
       "line 7: property name 'end_header' is not a plain name"},
      {fmt + vtx + "propertx float w\n" + face + data, "line 7: unknown keyword 'propertx'"},
      {fmt + vtx + "element face 1 2\n" + data, "line 7: expected 'element NAME COUNT'"},
      {"ply\nformat ascii 2.0\n" + vtx + face + data,
       "line 2: expected 'format ascii|binary_little_endian|binary_big_endian 1.0'"},
      {fmt + vtx + "property short4 q\n" + face + data, "line 7: property q: unknown type 'short4'"},
      {fmt + "element vertex 3\nproperty float x\nproperty float y\n" + face + "end_header\n0 0\n1 0\n0 1\n3 0 1 2\n",
       "element vertex (line 3) has no scalar property z"},
      {fmt + vtx + "element face 1\nproperty list uchar int indices\n" + data,
       "element face (line 7) has no list property vertex_indices"},
      {fmt + vtx + face + "end_header extra\n", "expected 'end_header' alone"},
      {fmt + "element vertex 30\nproperty float x\nproperty float y\nproperty float z\n" + face + data,
       "'element vertex 30' (line 3) needs at least 180 bytes (6 per vertex, ascii)"},
  };
  int k = 0;
  for (auto& [text, expected] : cases) {
    TmpFile f("header-" + std::to_string(k++) + ".ply", text);
    Outcome o = read_in_child(f.path);
    REQUIRE(o.finished);
    CAPTURE(text);
    if (expected.empty()) {
      CHECK(o.error == "");
    } else {
      CHECK(o.error.find(f.path) != std::string::npos);
      CHECK_MESSAGE(o.error.find(expected) != std::string::npos, o.error);
    }
  }
}

// fuzz_mesh crash-5fc901c7, kept as tests/data/bad/fuzz_off_count.off (written by make_bad.py): an OFF
// vertex count of 6.7e101, converted with long(); out of range that is undefined behaviour (UBSan).
// Counts must be integers in [0, 2^31 - 1]; NaN, fractions and huge values are refused by line.
TEST_CASE("mesh: io regression: OFF counts that are not integers in int range are refused, not converted") {
  const std::string path = std::string(MESHGRAD_SOURCE_DIR) + "/tests/data/bad/fuzz_off_count.off";
  Outcome o = read_in_child(path);
  REQUIRE_MESSAGE(o.finished, "read_mesh crashed on a huge OFF vertex count");
  CHECK(o.error.find(path) != std::string::npos);
  CHECK(o.error.find("line 2: expected 'vertex_count face_count edge_count' (integers in [0, 2147483647])") !=
        std::string::npos);
  const std::string tail = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const std::pair<std::string, bool> cases[] = {
      {"OFF\n3 1 0\n" + tail, true},    {"OFF\nnan 1 0\n" + tail, false},        {"OFF\n3 inf 0\n" + tail, false},
      {"OFF\n2.5 1 0\n" + tail, false}, {"OFF\n2147483648 1 0\n" + tail, false}, {"OFF\n-1 1 0\n" + tail, false}};
  int k = 0;
  for (auto& [text, ok] : cases) {
    CAPTURE(text);
    TmpFile f("off-count-" + std::to_string(k++) + ".off", text);
    Outcome r = read_in_child(f.path);
    REQUIRE(r.finished);
    if (ok) {
      CHECK(r.error == "");
    } else {
      CHECK_MESSAGE(r.error.find("line 2: expected 'vertex_count face_count edge_count'") != std::string::npos,
                    r.error);
    }
  }
}
