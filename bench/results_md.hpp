#pragma once
// Each benchmark owns one section of bench/RESULTS.md, between
// <!-- bench:NAME --> and <!-- /bench:NAME -->; running it replaces only that section.
#include <ctime>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/utsname.h>

#include "autograd/base/atomic_file.hpp"

namespace mg::bench {

// "AMD EPYC ... (2 cores), Linux 6.1" from /proc/cpuinfo and uname.
inline std::string machine_description() {
  std::ifstream in("/proc/cpuinfo");
  std::string line, model = "unknown CPU";
  int cores = 0;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0 && model == "unknown CPU") model = line.substr(line.find(':') + 2);
    if (line.rfind("processor", 0) == 0) ++cores;
  }
  utsname u{};
  uname(&u);
  return model + " (" + std::to_string(cores) + " logical cores), " + u.sysname + " " + u.release;
}

// "2026-12-16 16:30 UTC": when a section was measured.
inline std::string utc_stamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M UTC", &tm);
  return buf;
}

inline void update_results_section(const std::string& path, const std::string& name, const std::string& body) {
  std::string begin = "<!-- bench:" + name + " -->", end = "<!-- /bench:" + name + " -->";
  std::string old;
  {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    old = ss.str();
  }
  if (old.empty())
    old = "# Benchmark results\n\nEach section is written by the benchmark named in it; see bench/README.md.\n";
  std::string block = begin + "\n" + body + (body.empty() || body.back() == '\n' ? "" : "\n") + end;
  auto b = old.find(begin), e = old.find(end);
  std::string out = (b != std::string::npos && e != std::string::npos && e > b)
                        ? old.substr(0, b) + block + old.substr(e + end.size())
                        : old + (old.back() == '\n' ? "\n" : "\n\n") + block + "\n";
  write_file_atomic(path, out);
}

}  // namespace mg::bench
