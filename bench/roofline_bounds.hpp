#pragma once
// The roofline bound of each bench/compare.sh case (bench/README.md, "Roofline bound"): one step of
// the case, as bench_step runs it, under ag::OpProfile, whose counts are the step's own:
//   - GEMM FLOPs: every ag::gemm of the step (ag::gemm reports 2 m n k per product);
//   - bytes the kernels report they must move: the sparse Chebyshev recurrences (every slot pass
//     once, neighbour gathers once, the CSR once per product), pack / unpack, the ChebConv output
//     pass and its backward, mesh pooling; zero_grad and the optimiser's step (Adam: parameters,
//     gradients, m, v read, parameters, m, v written; SGD with momentum: the same without v);
//   - the other ops' bytes (elementwise, losses, reshape, concat, ...), ESTIMATED from their tensor
//     sizes (inputs read and output written, the output's gradient read and each input's gradient
//     read and written), for the ops that report neither GEMM FLOPs nor bytes of their own.
// The bound is the GEMM FLOPs at the measured GEMM rate plus all those bytes at the measured triad
// bandwidth: the step's ops run one after another, each at best at one of the two limits, and a
// GEMM's operand traffic is left to its FLOP term.
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "autograd/autograd.hpp"
#include "bench_net.hpp"

namespace mg::bench {

// What one step counts.
struct StepCount {
  double gemm_flop = 0, kernel_bytes = 0, estimated_bytes = 0, optimizer_bytes = 0;
  std::map<std::string, std::pair<double, double>> ops;  // per op: GEMM GFLOP, GB its bound counts

  double bytes() const { return kernel_bytes + estimated_bytes + optimizer_bytes; }
};

inline constexpr const char* kZeroGrad = "zero_grad";
inline constexpr const char* kOptimizerStep = "optimizer step";

// Runs `step` once under the profile and sorts its rows into the bound's terms. An op with bytes
// of its own counts those (with its FLOPs: a ChebConv node is GEMMs and sparse passes); an op with
// GEMM FLOPs only is a GEMM; any other op counts its estimate.
template <typename F>
StepCount count_step(F&& step) {
  ag::OpProfile::start();
  step();
  const std::map<std::string, ag::OpProfile::Stat> stats = ag::OpProfile::stats();
  ag::OpProfile::stop();
  StepCount c;
  for (const auto& [name, s] : stats) {
    const double flop = s.gflop * 1e9, moved = s.moved_mb * 1e6;
    double bytes = 0;
    if (name == kZeroGrad || name == kOptimizerStep) c.optimizer_bytes += bytes = moved;
    else if (moved > 0) c.kernel_bytes += bytes = moved;
    else if (flop == 0) c.estimated_bytes += bytes = s.estimated_mb * 1e6;
    c.gemm_flop += flop;
    c.ops[name] = {flop / 1e9, bytes / 1e9};
  }
  return c;
}

// A training step of a stage (or the coma case) with its optimiser, as bench_step's run_steps,
// with the work outside the tape charged to rows of its own.
template <typename Opt>
StepCount count_training_step(Setup& s, model::Stage stage, Opt& opt) {
  auto step = [&](bool charge) {
    s.net->store().zero_grad();
    if (charge) ag::OpProfile::charge(kZeroGrad);
    model::Losses<float> L = s.net->losses(stage, s.batch, s.mean);
    ag::backward(L.L_total);
    opt.step();
    if (charge) ag::OpProfile::charge(kOptimizerStep);
  };
  step(false);  // a warm-up, as the timed steps follow one (SGD's first step moves less)
  return count_step([&] { step(true); });
}

// The count of one case of bench_step (id, exp, fusion, e2e, cheb, coma) on graph g, batch B.
inline StepCount count_case(const std::string& kase, const Graph& g, int64_t B) {
  if (kase == "cheb") {
    ChebCase c(g, B, 128, 128);
    c.step();  // a warm-up, as before the timed steps
    return count_step([&] { c.step(); });
  }
  if (kase == "coma") {
    const Coma c = make_coma(g);
    Setup s(g, B, c.cfg, {}, c.graphs);
    auto sgd = make_sgd(s);
    return count_training_step(s, model::Stage::AE, sgd);
  }
  const model::Stage stage = stage_of(kase, "bench_roofline");
  Setup s(g, B);
  auto adam = make_adam(s, stage);
  return count_training_step(s, stage, adam);
}

// The machine limits the bound divides by.
struct Limits {
  double peak_gflops = 0, triad_gbs = 0;  // FP32 FMA peak (fma_peak.hpp), 2-thread triad
  int threads = 2;
};

// One JSON line of a case's bound (compare_table.py reads "bound_s").
inline nlohmann::json bound_json(const std::string& kase, int64_t V, int64_t B, const StepCount& c, const Limits& m) {
  const double gemm_s = c.gemm_flop / (m.peak_gflops * 1e9), memory_s = c.bytes() / (m.triad_gbs * 1e9);
  nlohmann::json ops = nlohmann::json::object();
  for (const auto& [name, v] : c.ops) ops[name] = {{"gemm_gflop", v.first}, {"gb", v.second}};
  return {{"impl", "bound"},
          {"case", kase},
          {"V", V},
          {"B", B},
          {"threads", m.threads},
          {"gemm_gflop", c.gemm_flop / 1e9},
          {"kernel_gb", c.kernel_bytes / 1e9},
          {"estimated_gb", c.estimated_bytes / 1e9},
          {"optimizer_gb", c.optimizer_bytes / 1e9},
          {"peak_gflops", m.peak_gflops},
          {"triad_gbs", m.triad_gbs},
          {"gemm_s", gemm_s},
          {"memory_s", memory_s},
          {"bound_s", gemm_s + memory_s},
          {"ops", ops}};
}

// Every case x vertices x batch of the lists, one JSON line each, a line of each on stderr.
inline std::vector<nlohmann::json> case_bounds(const std::vector<std::string>& cases, const std::vector<int>& vertices,
                                               const std::vector<int>& batches, const Limits& m) {
  std::vector<nlohmann::json> out;
  for (int v : vertices) {
    const Graph g = load_graph(v);
    for (const std::string& kase : cases)
      for (int B : batches) {
        const StepCount c = count_case(kase, g, B);
        nlohmann::json j = bound_json(kase, g.V, B, c, m);
        std::fprintf(stderr,
                     "bound %s V %lld B %d: GEMM %.2f GFLOP (%.4f s) + %.3f GB (kernels %.3f, estimated %.3f, "
                     "optimiser %.3f; %.4f s) = %.4f s\n",
                     kase.c_str(), (long long)g.V, B, c.gemm_flop / 1e9, j["gemm_s"].get<double>(), c.bytes() / 1e9,
                     c.kernel_bytes / 1e9, c.estimated_bytes / 1e9, c.optimizer_bytes / 1e9,
                     j["memory_s"].get<double>(), j["bound_s"].get<double>());
        out.push_back(std::move(j));
      }
  }
  return out;
}

}  // namespace mg::bench
