#pragma once
// Small pieces shared by bench_step and bench_roofline: wall-clock medians, the PERF-NOTES
// "noise" spin check, and the peak resident memory of this process.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace mg::bench {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

inline double median(std::vector<double> t) {
  if (t.empty()) return 0;
  std::sort(t.begin(), t.end());
  const size_t n = t.size();
  return n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
}

// Runs f() `warmup` times untimed (first touch, caches, allocator), then `reps` timed runs.
template <typename F>
std::vector<double> time_runs(int warmup, int reps, F&& f) {
  for (int i = 0; i < warmup; ++i) f();
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    auto a = Clock::now();
    f();
    t.push_back(seconds_since(a));
  }
  return t;
}

// Rate of a fixed FMA loop on 2 threads over 1 thread (~0.3 s in all). Near 2: both cores are
// ours; near 1: the second core is busy elsewhere and a 2-thread timing measures the scheduler.
// 8 independent chains per thread so that the loop is throughput-, not latency-bound.
inline double spin_check_ratio(double seconds = 0.3) {
  auto run = [](int threads, long iters) {
    auto a = Clock::now();
    double sink = 0;
#pragma omp parallel num_threads(threads) reduction(+ : sink)
    {
      double x[8];
      for (int k = 0; k < 8; ++k) x[k] = 1.0 + 1e-9 * (omp_get_thread_num() * 8 + k);
      for (long i = 0; i < iters; ++i)
        for (int k = 0; k < 8; ++k) x[k] = x[k] * 0.9999999 + 1e-9;
      for (int k = 0; k < 8; ++k) sink += x[k];
    }
    volatile double keep = sink;
    (void)keep;
    return seconds_since(a);
  };
  // Calibrate: iterations for ~seconds/3 of one thread's run; the same per-thread work on 2 threads.
  long iters = 1 << 20;
  double t = run(1, iters);
  iters = std::max(1L, long(double(iters) * (seconds / 3.0) / std::max(t, 1e-6)));
  const double t1 = run(1, iters), t2 = run(2, iters);
  return 2.0 * t1 / t2;  // (2 threads' work / t2) / (1 thread's work / t1)
}

// A field of /proc/self/status in bytes ("VmHWM", "VmRSS"); 0 when absent.
inline int64_t proc_status_bytes(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(field + ":", 0) == 0) return std::stoll(line.substr(field.size() + 1)) * 1024;
  return 0;
}

// Resets VmHWM to the current RSS (Linux >= 4.0: "5" to clear_refs), so that a later VmHWM is the
// peak of what ran in between. Returns false when the kernel refuses.
inline bool reset_peak_rss() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";
  out.flush();
  return bool(out);
}

}  // namespace mg::bench
