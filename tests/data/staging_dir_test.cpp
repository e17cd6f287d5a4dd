// StagingDir (models/data/staging_dir.hpp): what a killed earlier run left behind is cleaned up,
// and a previous output that a killed commit had moved aside comes back.
#include <doctest/doctest.h>

#include <fstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include "data_test_util.hpp"
#include "models/data/staging_dir.hpp"

using namespace mg;

namespace {

// The pid of a process that has exited and been reaped: no process has it now.
pid_t dead_pid() {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return pid;
}

std::string text(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void output(const std::string& dir, const std::string& content) {
  test::fs::create_directories(dir);
  test::write_text(dir + "/manifest.json", content);
}

}  // namespace

TEST_CASE("staging dir: a commit killed between its renames gets its previous output back") {
  const std::string root = test::scratch_dir("staging-old"), final_dir = root + "/PREP";
  const std::string pid = std::to_string(dead_pid());
  output(final_dir + ".old-" + pid, "previous");  // moved aside by the killed commit
  output(final_dir + ".tmp-" + pid, "new");       // its staged output, never renamed into place
  {
    data::StagingDir next(final_dir, "manifest.json");
    CHECK(test::fs::exists(next.path()));
  }
  CHECK(text(final_dir + "/manifest.json") == "previous");
  CHECK(!test::fs::exists(final_dir + ".old-" + pid));
  CHECK(!test::fs::exists(final_dir + ".tmp-" + pid));
}

TEST_CASE("staging dir: a commit killed after its second rename leaves the new output, the old one goes") {
  const std::string root = test::scratch_dir("staging-done"), final_dir = root + "/PREP";
  const std::string pid = std::to_string(dead_pid());
  output(final_dir, "new");
  output(final_dir + ".old-" + pid, "previous");
  { data::StagingDir next(final_dir, "manifest.json"); }
  CHECK(text(final_dir + "/manifest.json") == "new");
  CHECK(!test::fs::exists(final_dir + ".old-" + pid));
}

TEST_CASE("staging dir: folders of a live process and names that are not a pid are kept") {
  const std::string root = test::scratch_dir("staging-live"), final_dir = root + "/PREP";
  const std::string live = std::to_string(::getppid());
  output(final_dir + ".old-" + live, "live");
  output(final_dir + ".old-12x", "user's");
  { data::StagingDir next(final_dir, "manifest.json"); }
  CHECK(!test::fs::exists(final_dir));
  CHECK(text(final_dir + ".old-" + live + "/manifest.json") == "live");
  CHECK(text(final_dir + ".old-12x/manifest.json") == "user's");
}
