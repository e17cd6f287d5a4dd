#pragma once
// Command-line parsing for the subcommands. Options are read lazily in the order the command asks
// for them; finish() then rejects anything left over, so a misspelt option is a usage error (exit 2).
//   Args a(argc, argv, usage);        // argv[0] is the subcommand's name
//   if (a.help()) return 0;           // printed the usage
//   auto out = a.required("--out");
//   int threads = a.get_int("--threads", 2);
//   bool quiet = a.flag("--quiet");
//   auto files = a.positionals();     // last, after every option was read
//   a.finish();
#include <string>
#include <vector>

namespace mg::cli {

class Args {
 public:
  Args(int argc, char** argv, std::string usage);

  bool help();  // --help or -h: prints the usage to stdout and returns true
  bool flag(const std::string& name);
  bool has(const std::string& name) const;
  std::string get(const std::string& name, const std::string& fallback);
  std::string required(const std::string& name);
  std::vector<std::string> get_all(const std::string& name);  // a repeatable option
  long get_int(const std::string& name, long fallback);
  int get_int32(const std::string& name, int fallback);  // get_int, refusing values beyond int
  double get_double(const std::string& name, double fallback);
  std::vector<std::string> positionals();
  void finish() const;  // throws UsageError naming the first unknown option or extra argument

  const std::string& usage() const { return usage_; }
  const std::string& command() const { return command_; }

 private:
  long parse_int(const std::string& name, const std::string& v) const;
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
