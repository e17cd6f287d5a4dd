#pragma once
// Command-line parsing for the subcommands. Options are read lazily in the order the command asks
// for them; finish() then rejects anything left over, so a misspelt option is a usage error (exit 2).
//   Args a(argc, argv, usage);        // argv[0] is the subcommand's name
//   if (a.help()) return 0;           // printed the usage
//   auto out = a.required("--out");
//   int threads = a.get_int32("--threads", 2);
//   int steps = a.get_int32("--steps", 10, 1, 1000);   // a usage error outside 1..1000
//   uint64_t seed = a.get_seed("--seed", 1);
//   auto layout = a.required_choice("--layout", {"fwh", "coma"});
//   bool quiet = a.flag("--quiet");
//   auto files = a.positionals();     // last, after every option was read
//   a.finish();
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace mg::cli {

class Args {
 public:
  // command: the name messages give (default argv[0]); "dr decode" for Args(argc - 1, argv + 1, ...).
  Args(int argc, char** argv, std::string usage, std::string command = "");

  bool help();  // --help or -h: prints the usage to stdout and returns true
  bool flag(const std::string& name);
  bool has(const std::string& name) const;
  std::string get(const std::string& name, const std::string& fallback);
  std::string required(const std::string& name);
  std::vector<std::string> get_all(const std::string& name);  // a repeatable option
  long get_int(const std::string& name, long fallback);
  int get_int32(const std::string& name, int fallback);  // get_int, refusing values beyond int
  double get_double(const std::string& name, double fallback);
  // The same, refusing a given value outside [lo, hi] (the fallback is not checked):
  // "OPTION V is out of range (expected LO..HI)", or "(expected >= LO)" when hi is the type's maximum.
  long get_int(const std::string& name, long fallback, long lo, long hi = std::numeric_limits<long>::max());
  int get_int32(const std::string& name, int fallback, int lo, int hi = std::numeric_limits<int>::max());
  // A seed of the random streams: an integer >= 0.
  uint64_t get_seed(const std::string& name, uint64_t fallback);
  // One of `choices`: "OPTION is 'X', expected A, B or C" otherwise.
  std::string get_choice(const std::string& name, const std::string& fallback, const std::vector<std::string>& choices);
  std::string required_choice(const std::string& name, const std::vector<std::string>& choices);
  std::vector<std::string> positionals();
  void finish() const;  // throws UsageError naming the first unknown option or extra argument

  // For a command whose first argument names what it does (`meshgrad dr encode ...`): argv[1], which
  // must be one of `subs` (a usage error otherwise), or "" after printing the usage for --help / -h.
  // The options then parse as Args(argc - 1, argv + 1, usage, "<command> <sub>").
  static std::string subcommand(int argc, char** argv, const std::vector<std::string>& subs, const std::string& usage);

  const std::string& usage() const { return usage_; }
  const std::string& command() const { return command_; }

 private:
  long parse_int(const std::string& name, const std::string& v) const;
  void check_range(const std::string& name, long x, long lo, long hi) const;
  std::string check_choice(const std::string& name, const std::string& v,
                           const std::vector<std::string>& choices) const;
  std::string command_, usage_;
  std::vector<std::string> tokens_;
  std::vector<bool> used_;
};

// Every subcommand registers itself: static Command reg{"dr", "summary", run};
struct Command {
  using Fn = int (*)(int argc, char** argv);
  Command(const char* name, const char* summary, Fn fn);
  const char* name;
  const char* summary;
  Fn fn;
};
const std::vector<const Command*>& commands();

}  // namespace mg::cli
