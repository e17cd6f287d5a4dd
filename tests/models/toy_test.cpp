// The toy demo: training through the engine lowers the loss below a bar the untrained net misses,
// and `meshgrad toy` runs, writes its report and rejects unknown options.
#include <doctest/doctest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "autograd/base/error.hpp"
#include "models/train/toy_regression.hpp"

namespace fs = std::filesystem;

namespace {
int run_cli(const std::string& args) {
  std::string cmd = std::string("\"") + MESHGRAD_CLI + "\" " + args + " >/dev/null 2>&1";
  int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}
std::string read_all(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

TEST_CASE("toy: trained MSE falls below a bar the untrained network does not meet") {
  mg::model::ToyOptions o;
  o.steps = 1500;
  auto r = mg::model::train_toy(o);
  REQUIRE(r.loss.size() == 1500);
  const double bar = 0.02;  // sin(3x) has variance ~0.5; the noise floor is 0.05^2 = 0.0025
  CHECK(r.loss.front() > bar);
  CHECK(r.test_mse_untrained > bar);
  CHECK(r.final_loss < bar);
  CHECK(r.test_mse_trained < bar);
  CHECK(r.loss[100] < r.loss[0]);
  CHECK(r.final_loss < r.loss[100]);
}

TEST_CASE("toy: the same seed gives bit-identical loss histories, another seed does not") {
  mg::model::ToyOptions o;
  o.steps = 200;
  auto a = mg::model::train_toy(o), b = mg::model::train_toy(o);
  o.seed = 2;
  auto c = mg::model::train_toy(o);
  CHECK(a.loss == b.loss);
  CHECK(a.loss != c.loss);
  o.steps = 0;
  CHECK_THROWS_AS(mg::model::train_toy(o), mg::UsageError);
}

TEST_CASE("toy: the CLI writes report.md and loss.csv, and rejects bad options with exit 2") {
  fs::path dir = fs::temp_directory_path() / ("meshgrad-toy-test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  REQUIRE(run_cli("toy --out \"" + dir.string() + "\" --steps 50 --seed 3 --quiet") == 0);
  std::string report = read_all(dir / "report.md");
  CHECK(report.find("# meshgrad toy regression") != std::string::npos);
  CHECK(report.find("| 10 |") != std::string::npos);
  std::string csv = read_all(dir / "loss.csv");
  CHECK(csv.rfind("step,loss\n0,", 0) == 0);
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 51);
  CHECK(run_cli("toy --out \"" + dir.string() + "\" --bogus") == 2);
  CHECK(run_cli("toy --steps 0") == 2);
  CHECK(run_cli("toy --steps many") == 2);
  fs::remove_all(dir);
}
