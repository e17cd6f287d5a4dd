#pragma once
// A per-op profile of the tape: where a training step spends its time, by op name.
//
//   ag::OpProfile::start();   ... forward, backward, as often as wanted ...
//   std::cout << ag::OpProfile::table();   ag::OpProfile::stop();
//
// Backward time is exact: each node's closure is timed. Forward time is attributed by marks:
// an op's forward is the time since the previous op result was made (or since start() or the
// last backward), because ops compute their value before handing it to the tape. Code between
// ops that is not an op (batch loading, the optimiser) therefore lands on the next op; time it
// outside the profile. Off by default; when off it costs one branch per op. Per thread.
//
// Dense FLOPs: ag::gemm reports each product (2 m n k) through add_flops; they are attributed like
// the time (forward: to the next op made; backward: to the node whose closure ran), so the table
// shows each op's GEMM rate against the machine's (bench/RESULTS.md, roofline). The FLOP counter
// is process-wide (gemm may run inside another op's parallel region, on a worker thread that has
// no profile of its own), so profile one thread at a time when reading FLOPs.
//
// Bytes, for the roofline bound (bench/README.md, "Roofline bound"), two kinds per op:
//   - moved: what a kernel says it must move (the sparse Chebyshev and pooling kernels, the
//     ChebConv output pass, the optimiser, zero_grad report it through add_bytes, process-wide
//     and attributed like the FLOPs);
//   - estimated: from the tensor sizes alone, for every op: forward its inputs read and its output
//     written; backward the output's gradient read and each input's gradient read and written
//     (not the values a backward re-reads, so it is the least such an op can move).
// charge(name) attributes work outside the tape (the optimiser's step) as if it were an op.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

namespace mg::ag {

class OpProfile {
 public:
  using Clock = std::chrono::steady_clock;
  struct Stat {
    int64_t calls = 0;
    double forward_s = 0, backward_s = 0, output_mb = 0, gflop = 0;
    double moved_mb = 0, estimated_mb = 0;  // reported by kernels / from tensor sizes
  };

  static void start() {
    auto& p = self();
    p.on_ = true;
    p.stats_.clear();
    p.mark_ = Clock::now();
    if (!p.counting_) ++counting_threads(), p.counting_ = true;
    take_flops();
    take_bytes();
  }
  static void stop() {
    auto& p = self();
    p.on_ = false;
    if (p.counting_) --counting_threads(), p.counting_ = false;
  }
  static bool on() { return self().on_; }
  // True while any thread profiles: add_flops / add_bytes then count (for a count that costs a loop).
  static bool counting() { return counting_threads().load(std::memory_order_relaxed) > 0; }
  static const std::map<std::string, Stat>& stats() { return self().stats_; }

  // Called by make_result after the op's value exists (input_bytes: its inputs' values).
  static void forward_done(const char* op, double output_bytes, double input_bytes = 0) {
    auto& p = self();
    if (!p.on_) return;
    Stat& s = p.stats_[op];
    s.output_mb += output_bytes / 1e6;
    s.estimated_mb += (input_bytes + output_bytes) / 1e6;
    charge(op);  // the call, its time since the last mark and the counters
  }
  // Any thread; one relaxed load when no profile is on.
  static void add_flops(double flops) {
    if (counting_threads().load(std::memory_order_relaxed) > 0)
      flop_counter().fetch_add(int64_t(flops), std::memory_order_relaxed);
  }
  static void add_bytes(double bytes) {
    if (counting_threads().load(std::memory_order_relaxed) > 0)
      byte_counter().fetch_add(int64_t(bytes), std::memory_order_relaxed);
  }
  // estimated_bytes: the gradients this backward reads and writes, from their sizes.
  static void backward_done(const char* op, Clock::time_point begun, double estimated_bytes = 0) {
    auto& p = self();
    if (!p.on_) return;
    const auto now = Clock::now();
    Stat& s = p.stats_[op];
    s.backward_s += seconds(begun, now);
    s.estimated_mb += estimated_bytes / 1e6;
    take_counters(s);
    p.mark_ = now;
  }
  // The FLOPs and bytes reported since the last op, and the time since its mark, go to `name` as
  // one call: work that is no op on the tape (zero_grad, the optimiser's step) is then its own row.
  static void charge(const char* name) {
    auto& p = self();
    if (!p.on_) return;
    const auto now = Clock::now();
    Stat& s = p.stats_[name];
    ++s.calls;
    s.forward_s += seconds(p.mark_, now);
    take_counters(s);
    p.mark_ = now;
  }
  static void reset_mark() {
    self().mark_ = Clock::now();
    take_flops();
    take_bytes();
  }

  // Markdown: op, calls, forward s, backward s, share of the total, MB of outputs, GEMM GFLOP and
  // GFLOP/s (over the op's whole time); slowest first.
  static std::string table() {
    std::vector<std::pair<std::string, Stat>> rows(stats().begin(), stats().end());
    std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) {
      return a.second.forward_s + a.second.backward_s > b.second.forward_s + b.second.backward_s;
    });
    double total = 0;
    for (auto& r : rows) total += r.second.forward_s + r.second.backward_s;
    std::string out = "| op | calls | forward s | backward s | share | output MB | GEMM GFLOP | GFLOP/s |\n"
                      "|---|---|---|---|---|---|---|---|\n";
    char line[256];
    for (auto& [name, s] : rows) {
      const double t = s.forward_s + s.backward_s;
      std::snprintf(line, sizeof line, "| %s | %lld | %.4f | %.4f | %.1f %% | %.1f | %.2f | %.1f |\n", name.c_str(),
                    static_cast<long long>(s.calls), s.forward_s, s.backward_s, total > 0 ? 100.0 * t / total : 0.0,
                    s.output_mb, s.gflop, t > 0 ? s.gflop / t : 0.0);
      out += line;
    }
    double gflop = 0;
    for (auto& r : rows) gflop += r.second.gflop;
    std::snprintf(line, sizeof line, "| total | | | | %.4f s | | %.2f | %.1f |\n", total, gflop,
                  total > 0 ? gflop / total : 0.0);
    return out + line;
  }

 private:
  static OpProfile& self() {
    thread_local OpProfile p;
    return p;
  }
  static double seconds(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  }
  static std::atomic<int>& counting_threads() {
    static std::atomic<int> n{0};
    return n;
  }
  static std::atomic<int64_t>& flop_counter() {
    static std::atomic<int64_t> n{0};
    return n;
  }
  static std::atomic<int64_t>& byte_counter() {
    static std::atomic<int64_t> n{0};
    return n;
  }
  static double take_flops() { return double(flop_counter().exchange(0, std::memory_order_relaxed)); }
  static double take_bytes() { return double(byte_counter().exchange(0, std::memory_order_relaxed)); }
  static void take_counters(Stat& s) {
    s.gflop += take_flops() / 1e9;
    s.moved_mb += take_bytes() / 1e6;
  }

  bool on_ = false;
  Clock::time_point mark_{};
  bool counting_ = false;
  std::map<std::string, Stat> stats_;
};

}  // namespace mg::ag
