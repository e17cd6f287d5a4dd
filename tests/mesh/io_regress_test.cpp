// Regressions found by fuzzing the mesh reader (tests/fuzz/fuzz_mesh.cpp), inputs embedded. Each read
// runs in a child process with an alarm, so a reader that hangs fails this test in seconds instead
// of stalling the suite.
#include <doctest/doctest.h>

#include <csignal>
#include <cstdio>
#include <fstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include "autograd/error.hpp"
#include "mesh/io.hpp"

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

// read_mesh(path) in a child with a 10 s alarm; the error message comes back through a pipe.
Outcome read_in_child(const std::string& path) {
  int fd[2];
  REQUIRE(::pipe(fd) == 0);
  pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::close(fd[0]);
    ::alarm(10);
    std::string m;
    int code = 0;
    try {
      mg::mesh::read_mesh(path);
    } catch (const mg::Error& e) {
      m = e.what();
    } catch (...) {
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
// PLY header parser never returns. The reader must stop at its own header scan.
TEST_CASE("mesh: io regression: a PLY header without end_header is refused, not an endless loop") {
  TmpFile f("no-end-header.ply", from_hex(
      "706c790a666f726d61742062696e6172795f6c6974746c655f656e6469616e20312e300a656c656d656e742076657274"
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
  CHECK(o.error.find("no end_header") != std::string::npos);
}

// fuzz_mesh timeout-140a7f89: the header ends with "end_header#": OpenMesh reads tokens and never sees
// "end_header", so it loops as above; only the exact end_header line counts.
TEST_CASE("mesh: io regression: a PLY header ending in 'end_header#' is refused, not an endless loop") {
  TmpFile f("end-header-hash.ply", from_hex(
      "706c790a666f726d61742062696e6172795f6c6974746c655f656e6469616e20312e300a656c656d656e742076657274"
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
  CHECK(o.error.find("no end_header") != std::string::npos);
}

TEST_CASE("mesh: io regression: PLY counts larger than the file can hold are refused before OpenMesh reserves them") {
  const std::string head =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  TmpFile f("huge-count.ply", head + std::string(64, '\0'));
  Outcome o = read_in_child(f.path);
  REQUIRE(o.finished);
  CHECK(o.error.find(f.path) != std::string::npos);
  CHECK(o.error.find("declares 4000000000 vertices and 1 faces, more than a file of") != std::string::npos);
}
