// Data-parallel training steps of our DrNet (docs/scale-out.md) under mpirun, or alone as one
// process, as JSON lines: seconds per step, what GradSync moved and waited for in each step, the
// optimiser state and peak RSS per rank; and a pure gradient allreduce of the arena's size. See
// bench/README.md ("Data parallelism") and bench/dist.sh, which runs it against one process.
//
//   mpirun -np N bench_dist --case id|exp|fusion|e2e [--vertices V] [--batch B] [--warmup W] [--steps S]
//                           [--threads T] [--shard-optimizer] [--config FILE]
//   mpirun -np N bench_dist --allreduce [--reps R] ...        begin + reduce + allgather_grads, no backward
//   bench_dist --param-count --config FILE --vertices V          the network's arena size at V vertices
// --batch is the GLOBAL batch (default 16); each rank takes its part as the trainer does. --vertices
// 0 (default) is the ICT face graph (9409), below that a decimation, above it a triangulated grid
// stand-in (bench_net.hpp). --config takes the network's sizes (model) from a meshgrad config.
//
// A step is the trainer's distributed step (models/train/trainer.cpp): zero_grad, this rank's part
// of the global batch (ε drawn for the whole batch), the stage's losses, agree, GradSync::begin with
// w = n_r / B, backward with the hook, reduce, agree, then allgather_grads + Adam step or, sharded,
// the shard's Adam step + allgather_values, and the global loss terms. Alone, it is the
// single-process step (no GradSync), as in the trainer.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench_net.hpp"
#include "bench_util.hpp"
#include "layers/dist/grad_sync.hpp"
#include "models/train/rank_step.hpp"

using namespace mg;
using json = nlohmann::json;
namespace dist = mg::nn::dist;

namespace {

struct Options {
  std::string kase, config;
  int vertices = 0, batch = 16, warmup = 1, steps = 3, threads = 1, reps = 5;
  bool shard = false, allreduce = false, param_count = false;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(msg("bench_dist: ", a, " needs a value"));
      return argv[++i];
    };
    if (a == "--case") o.kase = value();
    else if (a == "--vertices") o.vertices = std::stoi(value());
    else if (a == "--batch") o.batch = std::stoi(value());
    else if (a == "--warmup") o.warmup = std::stoi(value());
    else if (a == "--steps") o.steps = std::stoi(value());
    else if (a == "--threads") o.threads = std::stoi(value());
    else if (a == "--reps") o.reps = std::stoi(value());
    else if (a == "--config") o.config = value();
    else if (a == "--shard-optimizer") o.shard = true;
    else if (a == "--allreduce") o.allreduce = true;
    else if (a == "--param-count") o.param_count = true;
    else throw UsageError(msg("bench_dist: unknown option '", a, "'"));
  }
  if (o.batch < 1 || o.steps < 1 || o.warmup < 0 || o.threads < 1 || o.reps < 1)
    throw UsageError("bench_dist: --batch, --steps, --threads, --reps must be >= 1 and --warmup >= 0");
  if (o.kase.empty() && !o.allreduce && !o.param_count)
    throw UsageError("bench_dist: give --case, --allreduce or --param-count (see the file header)");
  return o;
}

model::Config config_of(const Options& o) { return o.config.empty() ? model::Config{} : model::load_config(o.config); }

// What every JSON line says about where it ran.
json head(const Options& o, const char* kind, const bench::Graph& g, dist::Comm& comm) {
  return {{"impl", "meshgrad"},           {"kind", kind},         {"V", g.V},
          {"stand_in_graph", g.stand_in}, {"ranks", comm.size()}, {"threads", o.threads},
          {"mpi", dist::built_with_mpi()}};
}

// Every rank's value, in rank order.
std::vector<double> all_ranks(dist::Comm& comm, double mine) { return comm.allgather({mine}); }

double max_of(const std::vector<double>& v) { return v.empty() ? 0 : *std::max_element(v.begin(), v.end()); }

json run_stage(const Options& o, const bench::Graph& g, dist::Comm& comm) {
  const model::Stage stage = bench::stage_of(o.kase, "bench_dist");
  const model::Config cfg = config_of(o);
  // The whole global batch on every rank (the same seed), each rank stepping on its rows.
  bench::Setup s(g, o.batch, cfg.model, cfg.train);
  const model::Part part = model::rank_part(size_t(o.batch), comm.rank(), comm.size());
  model::Batch<float> mine;
  ag::Tensor<float> mean;
  if (part.count > 0) {
    mine.G = model::part_rows(s.batch.G, part);
    mine.G_id = model::part_rows(s.batch.G_id, part);
    mine.G_exp = model::part_rows(s.batch.G_exp, part);
    mean = model::part_rows(s.mean, part);
  }
  auto& store = s.net->store();
  std::unique_ptr<dist::GradSync> sync;
  if (comm.distributed()) sync = std::make_unique<dist::GradSync>(store, comm);
  const bool shard = sync && o.shard;
  nn::Adam<float> adam = bench::make_adam(s, stage, shard ? sync->shard_begin() : 0, shard ? sync->shard_end() : -1);
  if (sync) sync->set_active(adam);  // as the trainer: only the stage's trainable parameters move
  const double weight = double(part.count) / double(o.batch);

  std::vector<double> wait, gather, bytes, before_end;
  int64_t comm_bytes = 0;
  auto step = [&] {
    store.zero_grad();
    model::Losses<float> L;
    std::vector<double> local(1, std::nan(""));
    if (part.count > 0) {
      // ε for the whole batch, this rank's rows of it (the trainer draws it per step the same way).
      mine.eps_id = model::part_rows(s.batch.eps_id, part);
      mine.eps_exp = model::part_rows(s.batch.eps_exp, part);
      L = s.net->losses(stage, mine, mean);
      local[0] = double(L.L_total.value()[0]);
    }
    std::string bad = model::agree(comm, std::isfinite(local[0]) || part.count == 0 ? "" : "L_total");
    if (!bad.empty()) throw Error("bench_dist: non-finite " + bad);
    const int64_t b0 = comm.bytes_sent();
    if (sync) sync->begin(weight);
    if (part.count > 0) ag::backward(L.L_total, sync ? sync->hook() : nullptr);
    const std::string grad_bad = sync ? sync->reduce() : "";
    bad = model::agree(comm, grad_bad);
    if (!bad.empty()) throw Error("bench_dist: non-finite gradient in " + bad);
    if (shard) {
      adam.step();
      sync->allgather_values();
    } else {
      if (sync) sync->allgather_grads();
      adam.step();
    }
    model::global_terms(comm, local, part.count, size_t(o.batch));
    comm_bytes = comm.bytes_sent() - b0;
    if (sync) {
      const dist::SyncStats& st = sync->stats();
      wait.push_back(st.reduce_wait_seconds), gather.push_back(st.gather_seconds);
      bytes.push_back(double(st.bytes_sent)), before_end.push_back(double(st.buckets_before_end));
    }
  };
  for (int i = 0; i < o.warmup; ++i) step();
  wait.clear(), gather.clear(), bytes.clear(), before_end.clear();
  const bool reset = bench::reset_peak_rss();
  const std::vector<double> t = bench::time_runs(0, o.steps, step);

  const int64_t f = int64_t(sizeof(float));
  json j = head(o, "step", g, comm);
  j.update({{"case", o.kase},
            {"B", o.batch},
            {"rank_batch", all_ranks(comm, double(part.count))},
            {"warmup", o.warmup},
            {"steps", o.steps},
            {"shard_optimizer", shard},
            {"config", o.config},
            {"median_s", bench::median(t)},
            {"times", t},
            {"median_s_per_rank", all_ranks(comm, bench::median(t))},
            {"parameters", store.num_parameters()},
            {"arena_size", store.arena_size()},
            {"grad_bytes", store.arena_size() * f},
            {"buckets", sync ? int64_t(sync->buckets()) : int64_t(0)},
            {"adam_state_bytes_per_rank", all_ranks(comm, double((adam.m().numel() + adam.v().numel()) * f))},
            {"peak_rss_bytes_per_rank", all_ranks(comm, double(bench::proc_status_bytes("VmHWM")))},
            {"peak_reset", reset}});
  if (sync) {  // per step: medians on this rank, and the slowest rank's median
    // comm_bytes_sent is the Comm's count over the whole step (the agreements' few bytes too);
    // sync_stats_bytes_sent is GradSync's, from begin() to the gather.
    j["sync"] = {{"sync_stats_bytes_sent", bench::median(bytes)},
                 {"comm_bytes_sent", comm_bytes},
                 {"reduce_wait_s", bench::median(wait)},
                 {"reduce_wait_s_max_rank", max_of(all_ranks(comm, bench::median(wait)))},
                 {"gather_s", bench::median(gather)},
                 {"gather_s_max_rank", max_of(all_ranks(comm, bench::median(gather)))},
                 {"buckets_before_end", bench::median(before_end)}};
  }
  return j;
}

// The communication of a step alone: a full arena of gradients (every rank its own values)
// through begin(w) + reduce() + allgather_grads(), with no backward, so every bucket goes in
// reduce(). And the round trip of a one-number collective, the latency term of the scaling model.
json run_allreduce(const Options& o, const bench::Graph& g, dist::Comm& comm) {
  const model::Config cfg = config_of(o);
  model::DrNet<float> net(cfg.model, g.cheb, cfg.train);
  auto& store = net.store();
  store.allocate();
  dist::GradSync sync(store, comm);
  ag::clear_tape<float>();
  float* grads = store.grads();
  const float w = 1.0f / float(comm.size());
  std::vector<double> total, wait, gather;
  bench::time_runs(1, o.reps, [&] {
    const float fill = float(comm.rank() + 1);  // overwritten by the sum: refill for every repetition
    std::fill(grads, grads + store.arena_size(), fill);
    comm.barrier();
    const auto a = bench::Clock::now();
    sync.begin(w);
    sync.reduce();
    sync.allgather_grads();
    total.push_back(bench::seconds_since(a));
    wait.push_back(sync.stats().reduce_wait_seconds), gather.push_back(sync.stats().gather_seconds);
  });
  total.erase(total.begin()), wait.erase(wait.begin()), gather.erase(gather.begin());  // the warm-up
  std::vector<double> small;
  for (int i = 0; i < 20 * o.reps; ++i) {
    const auto a = bench::Clock::now();
    comm.allgather({1.0});
    small.push_back(bench::seconds_since(a));
  }
  const int64_t bytes = store.arena_size() * int64_t(sizeof(float));
  const double sec = max_of(all_ranks(comm, bench::median(total)));
  json j = head(o, "allreduce", g, comm);
  j.update({{"config", o.config},
            {"reps", o.reps},
            {"arena_size", store.arena_size()},
            {"grad_bytes", bytes},
            {"buckets", int64_t(sync.buckets())},
            {"median_s", sec},
            {"times", total},
            {"reduce_wait_s", bench::median(wait)},
            {"gather_s", bench::median(gather)},
            {"bytes_sent", sync.stats().bytes_sent},
            // What a ring allreduce would have needed at this speed: 2 (N-1)/N bytes per rank.
            {"algbw_bytes_per_s", sec > 0 ? double(bytes) / sec : 0.0},
            {"busbw_bytes_per_s", sec > 0 ? 2.0 * double(comm.size() - 1) / comm.size() * double(bytes) / sec : 0.0},
            {"small_collective_s", bench::median(small)}});
  return j;
}

json run_param_count(const Options& o, const bench::Graph& g) {
  const model::Config cfg = config_of(o);
  model::DrNet<float> net(cfg.model, g.cheb, cfg.train);
  int64_t batch = 0;
  for (auto& [name, sc] : cfg.train.stages) batch = std::max<int64_t>(batch, sc.batch);
  return {{"kind", "param_count"},
          {"config", o.config},
          {"mpi", dist::built_with_mpi()},
          {"V", g.V},
          {"stand_in_graph", g.stand_in},
          {"parameters", net.store().num_parameters()},
          {"arena_size", net.store().arena_size()},
          {"grad_bytes", net.store().arena_size() * int64_t(sizeof(float))},
          {"config_max_batch", batch}};
}

}  // namespace

int main(int argc, char** argv) try {
  const Options o = parse(argc, argv);
  dist::Comm::init();  // throws UsageError when mpirun started several ranks of a build without MPI
  dist::Comm& comm = dist::Comm::world();
  omp_set_num_threads(o.threads);
  const bench::Graph g = bench::load_graph(o.vertices);
  json j = o.param_count ? run_param_count(o, g) : o.allreduce ? run_allreduce(o, g, comm) : run_stage(o, g, comm);
  if (comm.rank() == 0) std::printf("%s\n", j.dump().c_str());
  std::fflush(stdout);
  dist::Comm::finalize();
  return 0;
} catch (const UsageError& e) {
  std::fprintf(stderr, "%s\n", e.what());
  return 2;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_dist: %s\n", e.what());
  return 1;
}
