// The option checks of models/cli/args.hpp as the commands report them: ranges, seeds, choices,
// subcommands; each a usage error (exit 2) whose message names the command, the option and the rule.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "tests/cli/fault_fixture.hpp"

namespace {

using mg::test::fault::cli;
using mg::test::fault::root;

// Exit 2 with `message` in the output.
void usage_error(const std::vector<std::string>& args, const std::string& message) {
  const auto r = cli(args);
  CHECK_MESSAGE(r.code == 2, args[0], ": ", r.err);
  CHECK_MESSAGE(r.err.find(message) != std::string::npos, args[0], ": ", r.err);
}

}  // namespace

TEST_CASE("cli args: an integer outside its range names the option, the value and the range") {
  const std::string out = root() + "/args";
  usage_error({"synth", "--out", out, "--seed", "-1"}, "meshgrad synth: --seed -1 is out of range (expected >= 0)");
  usage_error({"toy", "--steps", "0"}, "meshgrad toy: --steps 0 is out of range (expected >= 1)");
  usage_error({"prepare", "--data", out, "--layout", "fwh", "--out", out + "p", "--test-identities", "0"},
              "meshgrad prepare: --test-identities 0 is out of range (expected >= 1)");
  const std::vector<std::string> decode = {"dr",    "decode", "--ref", "r.obj",       "--dr",
                                           "d.npy", "--out",  "o.obj", "--iterations"};
  auto with = [](std::vector<std::string> v, const std::string& last) { return v.push_back(last), v; };
  usage_error(with(decode, "101"), "meshgrad dr decode: --iterations 101 is out of range (expected 0..100)");
  // An option read as an int is refused beyond int before its own range is checked.
  usage_error(with(decode, "4294967297"),
              "--iterations expects an integer in [-2147483648, 2147483647], got 4294967297");
  usage_error({"toy", "--seed", "x"}, "meshgrad toy: option --seed expects an integer, got 'x'");
  const std::vector<std::string> train = {"train", "--prep", out, "--config", out + ".json", "--out", out + "r"};
  usage_error(with(with(train, "--seed"), "-1"), "meshgrad train: --seed -1 is out of range (expected >= 0)");
  usage_error(with(with(train, "--threads"), "-2"), "meshgrad train: --threads -2 is out of range (expected >= 0)");
  const std::vector<std::string> eval = {"eval", "--run", out + "r"};
  usage_error(with(with(eval, "--figure-meshes"), "17"),
              "meshgrad eval: --figure-meshes 17 is out of range (expected 1..16)");
  usage_error(with(with(eval, "--fit-codes"), "-1"),
              "meshgrad eval: --fit-codes -1 is out of range (expected 0..10000)");
  usage_error(with(with(eval, "--fit-lr"), "0"), "meshgrad eval: --fit-lr must be in (0, 10]");
}

TEST_CASE("cli args: a choice outside its list, and a missing or unknown subcommand") {
  const std::string out = root() + "/args";
  usage_error({"prepare", "--data", out, "--layout", "xyz", "--out", out + "p"},
              "meshgrad prepare: --layout is 'xyz', expected fwh or coma");
  usage_error({"eval", "--run", out, "--fit-loss", "l2"},
              "meshgrad eval: --fit-loss is 'l2', expected features, vertices or both");
  usage_error({"eval", "--run", out, "--identities", "all"},
              "meshgrad eval: --identities is 'all', expected test or train");
  usage_error({"dr"}, "meshgrad dr: expected 'encode' or 'decode'");
  usage_error({"dr", "bogus", "--ref", "r.obj"},
              "meshgrad dr: unknown subcommand 'bogus' (expected 'encode' or 'decode')");
  usage_error({"mesh"}, "meshgrad mesh: expected 'info'");
  usage_error({"dr", "decode", "--ref", "r.obj", "--out", "o.obj"}, "meshgrad dr decode: missing required option --dr");
  usage_error({"mesh", "info", "a.obj", "--bogus"}, "meshgrad mesh info: unknown option '--bogus'");
  const auto help = cli({"mesh", "--help"});
  CHECK(help.code == 0);
  CHECK(help.err.find("usage: meshgrad mesh info") != std::string::npos);
}
