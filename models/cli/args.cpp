#include "models/cli/args.hpp"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include "autograd/base/error.hpp"

namespace mg::cli {

Args::Args(int argc, char** argv, std::string usage, std::string command)
    : command_(std::move(command)), usage_(std::move(usage)) {
  if (command_.empty() && argc > 0) command_ = argv[0];
  for (int i = 1; i < argc; ++i) tokens_.emplace_back(argv[i]);
  used_.assign(tokens_.size(), false);
}

namespace {

void print_usage(const std::string& usage) {
  std::fputs(usage.c_str(), stdout);
  if (usage.empty() || usage.back() != '\n') std::fputc('\n', stdout);
}

}  // namespace

bool Args::help() {
  for (size_t i = 0; i < tokens_.size(); ++i)
    if (tokens_[i] == "--help" || tokens_[i] == "-h") {
      print_usage(usage_);
      return true;
    }
  return false;
}

bool Args::flag(const std::string& name) {
  bool found = false;
  for (size_t i = 0; i < tokens_.size(); ++i)
    if (!used_[i] && tokens_[i] == name) used_[i] = found = true;
  return found;
}

bool Args::has(const std::string& name) const {
  for (size_t i = 0; i < tokens_.size(); ++i)
    if (tokens_[i] == name || tokens_[i].rfind(name + "=", 0) == 0) return true;
  return false;
}

std::vector<std::string> Args::get_all(const std::string& name) {
  std::vector<std::string> values;
  for (size_t i = 0; i < tokens_.size(); ++i) {
    if (used_[i]) continue;
    if (tokens_[i] == name) {
      if (i + 1 >= tokens_.size())
        throw UsageError(msg("meshgrad ", command_, ": option ", name, " needs a value\n", usage_));
      used_[i] = used_[i + 1] = true;
      values.push_back(tokens_[++i]);
    } else if (tokens_[i].rfind(name + "=", 0) == 0) {
      used_[i] = true;
      values.push_back(tokens_[i].substr(name.size() + 1));
    }
  }
  return values;
}

std::string Args::get(const std::string& name, const std::string& fallback) {
  auto v = get_all(name);
  if (v.size() > 1) throw UsageError(msg("meshgrad ", command_, ": option ", name, " given ", v.size(), " times"));
  return v.empty() ? fallback : v[0];
}

std::string Args::required(const std::string& name) {
  auto v = get_all(name);
  if (v.empty()) throw UsageError(msg("meshgrad ", command_, ": missing required option ", name, "\n", usage_));
  if (v.size() > 1) throw UsageError(msg("meshgrad ", command_, ": option ", name, " given ", v.size(), " times"));
  return v[0];
}

long Args::parse_int(const std::string& name, const std::string& v) const {
  char* end = nullptr;
  errno = 0;
  long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno == ERANGE)
    throw UsageError(msg("meshgrad ", command_, ": option ", name, " expects an integer, got '", printable(v), "'"));
  return x;
}

int Args::get_int32(const std::string& name, int fallback) {
  const long x = get_int(name, fallback);
  if (x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max())
    throw UsageError(msg("meshgrad ", command_, ": option ", name, " expects an integer in [",
                         std::numeric_limits<int>::min(), ", ", std::numeric_limits<int>::max(), "], got ", x));
  return int(x);
}

long Args::get_int(const std::string& name, long fallback) {
  auto v = get(name, "");
  return v.empty() ? fallback : parse_int(name, v);
}

double Args::get_double(const std::string& name, double fallback) {
  auto v = get(name, "");
  if (v.empty()) return fallback;
  char* end = nullptr;
  double x = std::strtod(v.c_str(), &end);
  if (*end != '\0')
    throw UsageError(msg("meshgrad ", command_, ": option ", name, " expects a number, got '", printable(v), "'"));
  return x;
}

void Args::check_range(const std::string& name, long x, long lo, long hi) const {
  if (x >= lo && x <= hi) return;
  const std::string range = hi == std::numeric_limits<long>::max() ? msg(">= ", lo) : msg(lo, "..", hi);
  throw UsageError(msg("meshgrad ", command_, ": ", name, " ", x, " is out of range (expected ", range, ")"));
}

long Args::get_int(const std::string& name, long fallback, long lo, long hi) {
  const bool given = has(name);
  const long x = get_int(name, fallback);
  if (given) check_range(name, x, lo, hi);
  return x;
}

int Args::get_int32(const std::string& name, int fallback, int lo, int hi) {
  const bool given = has(name);
  const int x = get_int32(name, fallback);
  if (given) check_range(name, x, lo, hi == std::numeric_limits<int>::max() ? std::numeric_limits<long>::max() : hi);
  return x;
}

uint64_t Args::get_seed(const std::string& name, uint64_t fallback) {
  return uint64_t(get_int(name, long(fallback), 0));
}

namespace {

// "a", "a or b", "a, b or c", each between `quote`s.
std::string alternatives(const std::vector<std::string>& choices, const char* quote = "") {
  std::string out;
  for (size_t i = 0; i < choices.size(); ++i)
    out += std::string(i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ") + quote + choices[i] + quote;
  return out;
}

}  // namespace

std::string Args::check_choice(const std::string& name, const std::string& v,
                               const std::vector<std::string>& choices) const {
  for (const std::string& c : choices)
    if (v == c) return v;
  throw UsageError(
      msg("meshgrad ", command_, ": ", name, " is '", printable(v), "', expected ", alternatives(choices)));
}

std::string Args::get_choice(const std::string& name, const std::string& fallback,
                             const std::vector<std::string>& choices) {
  const bool given = has(name);
  const std::string v = get(name, fallback);
  return given ? check_choice(name, v, choices) : v;
}

std::string Args::required_choice(const std::string& name, const std::vector<std::string>& choices) {
  return check_choice(name, required(name), choices);
}

std::string Args::subcommand(int argc, char** argv, const std::vector<std::string>& subs, const std::string& usage) {
  const std::string command = argc > 0 ? argv[0] : "", first = argc > 1 ? argv[1] : "";
  if (first == "--help" || first == "-h") {
    print_usage(usage);
    return "";
  }
  const std::string expected = alternatives(subs, "'");
  if (argc < 2) throw UsageError(msg("meshgrad ", command, ": expected ", expected, "\n", usage));
  for (const std::string& s : subs)
    if (first == s) return first;
  throw UsageError(
      msg("meshgrad ", command, ": unknown subcommand '", printable(first), "' (expected ", expected, ")\n", usage));
}

std::vector<std::string> Args::positionals() {
  std::vector<std::string> out;
  for (size_t i = 0; i < tokens_.size(); ++i)
    if (!used_[i] && (tokens_[i].size() < 2 || tokens_[i].rfind("--", 0) != 0)) {
      used_[i] = true;
      out.push_back(tokens_[i]);
    }
  return out;
}

void Args::finish() const {
  for (size_t i = 0; i < tokens_.size(); ++i)
    if (!used_[i]) {
      bool option = tokens_[i].rfind("--", 0) == 0;
      throw UsageError(msg("meshgrad ", command_, ": ", option ? "unknown option '" : "unexpected argument '",
                           printable(tokens_[i]), "'\n", usage_));
    }
}

static std::vector<const Command*>& registry() {
  static std::vector<const Command*> r;
  return r;
}

Command::Command(const char* n, const char* s, Fn f) : name(n), summary(s), fn(f) { registry().push_back(this); }

const std::vector<const Command*>& commands() { return registry(); }

}  // namespace mg::cli
