// Seconds per training step of our DrNet (docs/model.md), the cases of bench/README.md, as JSON lines that
// bench/compare.sh pairs with bench/peer/torch_drnet.py. Also writes the graph (and, for the
// correctness check, the initial parameters, inputs and expected values) that the peer reads.
//
//   bench_step --case id|exp|fusion|e2e|cheb|coma|shapes [--vertices N] [--batch B] [--warmup W] [--steps S] [--threads T]
//   bench_step --case e2e --memory ...     peak RSS of the steps (VmHWM after a reset) and the floor
//   bench_step --export-graph FILE [--vertices N]             graph + network sizes for the peer
//   bench_step --export-coma FILE [--vertices N]              the coma case's hierarchy + sizes (torch_coma.py)
//   bench_step --check FILE [--vertices N] [--batch B]       + parameters, a batch, first-step values
//   bench_step --check FILE --case coma [--vertices N] ...    the same for the coma case (no timing)
//   bench_step --case ... --profile                             + one step split by op (stderr)
//   bench_step --case shapes --shape 18:256                     only that ChebConv (any sizes)
//   bench_step ... --group-bytes N                              the theta-first layers' group size (cheb_group)
//   bench_step --spin                                          the 1- vs 2-thread FMA check
// --vertices 0 (default) is the ICT face graph (9409); a smaller N decimates it to about N vertices,
// a larger one is a triangulated grid stand-in of N vertices (bench_net.hpp).
// A step is what models/train/train.cpp does: zero_grad, the stage's losses, backward, Adam step
// (trainable prefix of the stage; the fusion stage's branches run frozen under NoGrad).
// The coma case is the coma variant's one stage (ae: L_rec) with SGD + momentum 0.9, COMA's
// network on a hierarchy of 4 down-samplings by 4 of the graph's mesh (bench_net.hpp make_coma).
#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "autograd/autograd.hpp"
#include "bench_net.hpp"
#include "bench_util.hpp"
#include "layers/safetensors.hpp"

using namespace mg;
using json = nlohmann::json;
using bench::Graph;
using bench::load_graph;
using bench::make_adam;
using bench::Setup;

namespace {

struct Options {
  std::string kase, export_graph, export_coma, check;
  int vertices = 0, batch = 1, warmup = 2, steps = 5, threads = 2;
  int fin = 0, fout = 0;  // --shape FIN:FOUT, for --case shapes: only that layer
  bool memory = false, spin = false, profile = false;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(msg("bench_step: ", a, " needs a value"));
      return argv[++i];
    };
    if (a == "--case") o.kase = value();
    else if (a == "--vertices") o.vertices = std::stoi(value());
    else if (a == "--batch") o.batch = std::stoi(value());
    else if (a == "--warmup") o.warmup = std::stoi(value());
    else if (a == "--steps") o.steps = std::stoi(value());
    else if (a == "--threads") o.threads = std::stoi(value());
    else if (a == "--export-graph") o.export_graph = value();
    else if (a == "--export-coma") o.export_coma = value();
    else if (a == "--check") o.check = value();
    else if (a == "--memory") o.memory = true;
    else if (a == "--spin") o.spin = true;
    else if (a == "--profile") o.profile = true;
    else if (a == "--group-bytes") nn::detail::set_cheb_group_bytes(std::stoll(value()));
    else if (a == "--shape") {
      const std::string v = value();
      const size_t c = v.find(':');
      if (c == std::string::npos) throw UsageError(msg("bench_step: --shape expects FIN:FOUT, got '", v, "'"));
      o.fin = std::stoi(v.substr(0, c)), o.fout = std::stoi(v.substr(c + 1));
      if (o.fin < 1 || o.fout < 1) throw UsageError(msg("bench_step: --shape sizes must be >= 1, got '", v, "'"));
    } else throw UsageError(msg("bench_step: unknown option '", a, "'"));
  }
  if (o.batch < 1 || o.steps < 1 || o.warmup < 0 || o.threads < 1)
    throw UsageError("bench_step: --batch, --steps, --threads must be >= 1 and --warmup >= 0");
  return o;
}

json network_json(const model::ModelConfig& c, const model::TrainConfig& t, int64_t V) {
  return {{"V", V},
          {"d", c.feature_dim()},
          {"K", c.cheb_order},
          {"enc_channels", c.enc_channels},
          {"id_bottleneck", c.id_bottleneck},
          {"exp_bottleneck", c.exp_bottleneck},
          {"hidden", c.hidden},
          {"latent_id", c.latent_id},
          {"latent_exp", c.latent_exp},
          {"fusion_pre", c.fusion_pre},
          {"fusion_residual", c.fusion_residual},
          {"fusion_post", c.fusion_post},
          {"alpha_id_kld", t.alpha_id_kld},
          {"alpha_exp_kld", t.alpha_exp_kld},
          {"lr", 1e-4},
          {"beta1", t.beta1},
          {"beta2", t.beta2},
          {"eps", t.eps},
          {"leaky_slope", nn::kLeakySlope}};
}

void add_csr(nn::SafetensorsWriter& w, const std::string& name, const Csr<float>& L) {
  w.add(name + ".row_ptr", {int64_t(L.row_ptr.size())}, L.row_ptr.data());
  w.add(name + ".col", {int64_t(L.col.size())}, L.col.data());
  w.add(name + ".val", {int64_t(L.val.size())}, L.val.data());
}
void add_graph(nn::SafetensorsWriter& w, const Csr<float>& L) { add_csr(w, "graph", L); }

// The coma network as the peer builds it (bench/peer/torch_coma.py): sizes, per level the
// vertices, and the optimiser.
json coma_json(const bench::Coma& c) {
  std::vector<int64_t> vertices;
  for (int l = 0; l <= c.levels(); ++l) vertices.push_back(c.graphs->vertices(l));
  return {{"variant", "coma"},
          {"V", vertices[0]},
          {"d", c.cfg.feature_dim()},
          {"K", c.cfg.cheb_order},
          {"filters", c.cfg.coma_filters},
          {"latent", c.cfg.latent_ae},
          {"factor", c.cfg.sampling_factor},
          {"levels", c.levels()},
          {"levels_wanted", c.levels_wanted},
          {"fewer_levels_why", c.fewer_levels_why},
          {"vertices", vertices},
          {"optimizer", "sgd"},
          {"lr", bench::kComaLr},
          {"momentum", bench::kComaMomentum}};
}

// Every level's scaled Laplacian (coma.L{l}, l = 0 .. n) and D_l, U_l (coma.D{l}, coma.U{l}), as
// the network uses them (float), CSR arrays each.
void add_coma(nn::SafetensorsWriter& w, const bench::Coma& c) {
  for (int l = 0; l <= c.levels(); ++l) add_csr(w, "coma.L" + std::to_string(l), *c.graphs->cheb[size_t(l)]->op);
  for (int l = 0; l < c.levels(); ++l) {
    add_csr(w, "coma.D" + std::to_string(l), *c.graphs->down[size_t(l)]->op);
    add_csr(w, "coma.U" + std::to_string(l), *c.graphs->up[size_t(l)]->op);
  }
  w.set_metadata("network", coma_json(c).dump());
}

// Bytes the tape keeps for backward right now: every node value once, plus each expand-first
// cheb_conv node's Tcat [V][B][K][Fin] (captured by its closure, not a node value: K*Fin = theta
// rows); a theta-first node keeps nothing of its own (layers/cheb_conv_nodes.hpp).
int64_t tape_activation_bytes() {
  std::set<const float*> seen;
  int64_t bytes = 0;
  for (auto& n : ag::tape<float>()) {
    if (seen.insert(n->value.data()).second) bytes += n->value.numel() * int64_t(sizeof(float));
    if (std::string(n->op).rfind("cheb_conv", 0) == 0) {
      const auto& x = n->inputs.at(0)->value;   // [B, V, Fin]
      const auto& th = n->inputs.at(1)->value;  // [K*Fin, Fout]
      if (!nn::cheb_theta_first(x.size(2), th.size(1)))
        bytes += x.size(0) * x.size(1) * th.size(0) * int64_t(sizeof(float));
    }
  }
  return bytes;
}

// The fields every timing case reports: what ran, on what, and its step times.
json timing_json(const Options& o, const Graph& g, const std::string& kase, const std::vector<double>& t) {
  return {{"impl", "meshgrad"},
          {"case", kase},
          {"V", g.V},
          {"B", o.batch},
          {"threads", o.threads},
          {"warmup", o.warmup},
          {"steps", o.steps},
          {"median_s", bench::median(t)},
          {"times", t}};
}

// The timed steps of a stage with its optimiser (state_copies: parameter-sized arenas of values,
// gradients and optimiser state, for the memory floor: 4 for Adam, 3 for SGD with momentum).
json run_steps(const Options& o, const Graph& g, Setup& s, model::Stage stage, nn::Adam<float>& adam,
               int64_t state_copies) {
  auto& store = s.net->store();
  int64_t act_bytes = 0;
  auto step = [&] {
    store.zero_grad();
    model::Losses<float> L = s.net->losses(stage, s.batch, s.mean);
    if (!act_bytes) act_bytes = tape_activation_bytes();
    ag::backward(L.L_total);
    adam.step();
  };
  const bool reset = o.memory && bench::reset_peak_rss();
  const int64_t rss_before = bench::proc_status_bytes("VmRSS");
  auto t = bench::time_runs(o.warmup, o.steps, step);
  if (o.profile) {  // one more step, split into its parts and the tape's ops (stderr)
    using C = std::chrono::steady_clock;
    auto secs = [](C::time_point a) { return std::chrono::duration<double>(C::now() - a).count(); };
    const auto cache0 = ag::BlockCache::instance().stats();
    auto a = C::now();
    store.zero_grad();
    const double t_zero = secs(a);
    ag::OpProfile::start();
    model::Losses<float> L = s.net->losses(stage, s.batch, s.mean);
    ag::backward(L.L_total);
    ag::OpProfile::stop();
    a = C::now();
    adam.step();
    const double t_adam = secs(a);
    const auto cache1 = ag::BlockCache::instance().stats();
    std::fprintf(stderr,
                 "profile %s V=%lld B=%lld: zero_grad %.4f s, adam %.4f s; block cache this step: %zu hits, %zu new "
                 "mappings, %.0f MB mapped; tape:\n%s",
                 o.kase.c_str(), (long long)g.V, (long long)o.batch, t_zero, t_adam, cache1.hits - cache0.hits,
                 cache1.misses - cache0.misses, double(cache1.mapped_bytes) / 1e6, ag::OpProfile::table().c_str());
  }
  json j = timing_json(o, g, o.kase, t);
  if (o.memory) {
    const int64_t P = store.num_parameters(), f = int64_t(sizeof(float));
    const int64_t inputs = 4 * s.batch.G.numel() * f;
    j["peak_rss_bytes"] = bench::proc_status_bytes("VmHWM");
    j["peak_reset"] = reset;
    j["rss_before_steps_bytes"] = rss_before;
    j["parameters"] = P;
    j["floor_state_bytes"] = state_copies * P * f;  // params + grads + Adam m, v (SGD: momentum)
    j["floor_activation_bytes"] = act_bytes + inputs;
    j["floor_bytes"] = state_copies * P * f + act_bytes + inputs;
  }
  return j;
}

json run_stage(const Options& o, const Graph& g) {
  const model::Stage stage = bench::stage_of(o.kase, "bench_step");
  Setup s(g, o.batch);
  auto adam = make_adam(s, stage);
  return run_steps(o, g, s, stage, adam, 4);
}

// The coma case: L_rec of the coma variant, backward, SGD with momentum.
json run_coma(const Options& o, const Graph& g) {
  const bench::Coma c = bench::make_coma(g);
  Setup s(g, o.batch, c.cfg, {}, c.graphs);
  auto sgd = bench::make_sgd(s);
  json j = run_steps(o, g, s, model::Stage::AE, sgd, 3);
  j["coma"] = coma_json(c);
  j["parameters"] = s.net->store().num_parameters();
  return j;
}

// Seconds of each timed ChebConv fin -> fout forward + backward (bench_net.hpp ChebCase).
std::vector<double> time_cheb(const Options& o, const Graph& g, int64_t fin, int64_t fout) {
  bench::ChebCase c(g, o.batch, fin, fout);
  return bench::time_runs(o.warmup, o.steps, [&] { c.step(); });
}

// ChebConv 128 -> 128 alone.
json run_cheb(const Options& o, const Graph& g) {
  auto t = time_cheb(o, g, 128, 128);
  return timing_json(o, g, "cheb", t);
}

// Every ChebConv shape of the network (docs/model.md) alone, with its GEMM FLOPs: which layers sit far
// from the GEMM rate is where a step's time beyond the GEMM floor goes.
json run_shapes(const Options& o, const Graph& g) {
  const int64_t B = o.batch, K = 3;
  const std::pair<int64_t, int64_t> shapes[] = {{9, 128},  {128, 64},  {64, 64},   {64, 3}, {64, 1},
                                                {18, 256}, {256, 128}, {128, 128}, {64, 9}};
  json rows = json::array();
  std::vector<std::pair<int64_t, int64_t>> run(std::begin(shapes), std::end(shapes));
  if (o.fin) run = {{o.fin, o.fout}};
  for (auto [fin, fout] : run) {
    const double sec = bench::median(time_cheb(o, g, fin, fout));
    const double flops = 3 * 2.0 * double(B * g.V * K * fin * fout);  // y, dTheta, dx: one product each
    std::fprintf(stderr, "ChebConv %3lld -> %3lld  V %lld B %lld: %8.2f ms, GEMM %6.2f GFLOP at %5.1f GFLOP/s\n",
                 (long long)fin, (long long)fout, (long long)g.V, (long long)B, 1e3 * sec, flops / 1e9,
                 flops / sec / 1e9);
    rows.push_back({{"in", fin}, {"out", fout}, {"median_s", sec}, {"gemm_flop", flops}});
  }
  return {{"impl", "meshgrad"}, {"case", "shapes"}, {"V", g.V}, {"B", B}, {"threads", o.threads}, {"layers", rows}};
}

double l2(const float* p, int64_t n) {
  double s = 0;
  for (int64_t i = 0; i < n; ++i) s += double(p[i]) * double(p[i]);
  return std::sqrt(s);
}

json terms_json(const model::Losses<float>& L) {
  json j;
  auto put = [&](const char* name, const ag::Var<float>& v) {
    if (v.defined()) j[name] = double(v.value()[0]);
  };
  put("L_id", L.L_id), put("L_id_kld", L.L_id_kld), put("L_exp", L.L_exp), put("L_exp_kld", L.L_exp_kld);
  put("L_rec", L.L_rec), put("L_dis", L.L_dis), put("L_total", L.L_total);
  return j;
}

// The peer's correctness check: from the same initial parameters and batch, each stage's loss
// terms, the gradient norm of every parameter after backward, and L_total after one Adam step.
void write_check(const Options& o, const Graph& g) {
  Setup s(g, o.batch);
  auto& store = s.net->store();
  const ag::Tensor<float> initial = ag::Tensor<float>::view(store.values(), {store.arena_size()}).clone();
  json expected;
  for (const model::Stage stage : model::stages(model::ModelConfig{})) {
    const char* name = model::stage_name(stage);
    std::copy(initial.data(), initial.data() + initial.numel(), store.values());
    auto adam = make_adam(s, stage);
    store.zero_grad();
    model::Losses<float> L = s.net->losses(stage, s.batch, s.mean);
    json c{{"terms", terms_json(L)}};
    ag::backward(L.L_total);
    json norms;
    for (auto& e : store.entries()) norms[e.name] = l2(store.grads() + e.offset, e.numel);
    c["grad_norms"] = norms;
    adam.step();
    {
      ag::NoGrad ng;
      c["L_total_after_step"] = double(s.net->losses(stage, s.batch, s.mean).L_total.value()[0]);
    }
    expected[name] = c;
  }
  std::copy(initial.data(), initial.data() + initial.numel(), store.values());

  nn::SafetensorsWriter w;
  add_graph(w, *g.cheb->op);
  for (auto& e : store.entries()) w.add("param." + e.name, e.shape, initial.data() + e.offset);
  w.add("input.G", s.batch.G.shape(), s.batch.G.data());
  w.add("input.G_id", s.batch.G_id.shape(), s.batch.G_id.data());
  w.add("input.G_exp", s.batch.G_exp.shape(), s.batch.G_exp.data());
  w.add("input.eps_id", s.batch.eps_id.shape(), s.batch.eps_id.data());
  w.add("input.eps_exp", s.batch.eps_exp.shape(), s.batch.eps_exp.data());
  w.add("input.mean", s.mean.shape(), s.mean.data());
  w.set_metadata("network", network_json(s.cfg, s.train, g.V).dump());
  w.set_metadata("expected", expected.dump());
  w.write(o.check);
  std::printf("%s\n",
              json{{"impl", "meshgrad"}, {"check_file", o.check}, {"V", g.V}, {"B", o.batch}, {"expected", expected}}
                  .dump()
                  .c_str());
}

// The coma case's check: from our initial parameters and one batch, L_rec, every parameter's
// gradient norm after backward and L_rec after one SGD step, with the hierarchy's matrices and the
// level Laplacians the network uses, for torch_coma.py --check.
void write_coma_check(const Options& o, const Graph& g) {
  const bench::Coma c = bench::make_coma(g);
  Setup s(g, o.batch, c.cfg, {}, c.graphs);
  auto& store = s.net->store();
  const ag::Tensor<float> initial = ag::Tensor<float>::view(store.values(), {store.arena_size()}).clone();
  auto sgd = bench::make_sgd(s);
  store.zero_grad();
  model::Losses<float> L = s.net->losses(model::Stage::AE, s.batch, s.mean);
  json e{{"terms", terms_json(L)}};
  ag::backward(L.L_total);
  json norms;
  for (auto& en : store.entries()) norms[en.name] = l2(store.grads() + en.offset, en.numel);
  e["grad_norms"] = norms;
  sgd.step();
  {
    ag::NoGrad ng;
    e["L_total_after_step"] = double(s.net->losses(model::Stage::AE, s.batch, s.mean).L_total.value()[0]);
  }
  const json expected{{"coma", e}};
  nn::SafetensorsWriter w;
  add_coma(w, c);
  for (auto& en : store.entries()) w.add("param." + en.name, en.shape, initial.data() + en.offset);
  w.add("input.G", s.batch.G.shape(), s.batch.G.data());
  w.set_metadata("expected", expected.dump());
  w.write(o.check);
  std::printf("%s\n", json{{"impl", "meshgrad"}, {"check_file", o.check}, {"V", g.V}, {"B", o.batch},
                           {"coma", coma_json(c)}, {"expected", expected}}
                          .dump()
                          .c_str());
}

}  // namespace

int main(int argc, char** argv) try {
  const Options o = parse(argc, argv);
  omp_set_num_threads(o.threads);
  if (o.spin) {
    std::printf("%s\n", json{{"spin_check", bench::spin_check_ratio()}}.dump().c_str());
    return 0;
  }
  if (o.kase.empty() && o.export_graph.empty() && o.export_coma.empty() && o.check.empty())
    throw UsageError("bench_step: give --case, --export-graph, --export-coma, --check or --spin (see the file header)");
  const Graph g = load_graph(o.vertices);
  if (!o.export_graph.empty()) {
    nn::SafetensorsWriter w;
    add_graph(w, *g.cheb->op);
    w.set_metadata("network", network_json(model::ModelConfig{}, model::TrainConfig{}, g.V).dump());
    w.write(o.export_graph);
    std::printf("%s\n", json{{"graph_file", o.export_graph}, {"V", g.V}, {"nnz", g.cheb->op->nnz()}}.dump().c_str());
  }
  if (!o.export_coma.empty()) {
    const bench::Coma c = bench::make_coma(g);
    nn::SafetensorsWriter w;
    add_coma(w, c);
    w.write(o.export_coma);
    std::printf("%s\n", json{{"coma_file", o.export_coma}, {"V", g.V}, {"coma", coma_json(c)}}.dump().c_str());
  }
  const bool coma_check = !o.check.empty() && o.kase == "coma";
  if (coma_check) write_coma_check(o, g);
  else if (!o.check.empty()) write_check(o, g);
  if (!o.kase.empty() && !coma_check) {
    json j = o.kase == "cheb"     ? run_cheb(o, g)
             : o.kase == "shapes" ? run_shapes(o, g)
             : o.kase == "coma"   ? run_coma(o, g)
                                  : run_stage(o, g);
    std::printf("%s\n", j.dump().c_str());
  }
  return 0;
} catch (const UsageError& e) {
  std::fprintf(stderr, "%s\n", e.what());
  return 2;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_step: %s\n", e.what());
  return 1;
}
