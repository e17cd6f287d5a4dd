#pragma once
// The network a step benchmark trains, shared by bench_step and bench_dist so that both time the
// same thing: the face graph, the model with a random normalised batch, the stage's optimiser.
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>

#include "autograd/autograd.hpp"
#include "layers/adam.hpp"
#include "mesh/decimate.hpp"
#include "mesh/io.hpp"
#include "mesh/sampling.hpp"
#include "models/net/cheb_graph.hpp"
#include "models/net/dr_net.hpp"

namespace mg::bench {

// The face graph: the ICT neutral, or its decimation to about `target` vertices.
struct Graph {
  std::shared_ptr<const nn::ChebGraph<float>> cheb;
  int64_t V = 0;
  bool stand_in = false;  // a triangulated grid (a `target` above the ICT face's vertex count)
  mesh::Vertices pos;     // the mesh's positions and faces (not for the grid stand-in): the coma
  mesh::Faces F;          // case's hierarchy is built from them
};

// A triangulated grid of exactly n vertices (rows of c = round(sqrt n), the last one partial), for
// a vertex count no mesh of ours has (the paper's 11510-vertex FaceWarehouse topology): interior
// vertices have 6 neighbours like a face mesh's, so the sparse products cost about the same per vertex.
inline mesh::Faces grid_faces(int n) {
  const int c = std::max(2, int(std::lround(std::sqrt(double(n)))));
  std::vector<std::array<int, 3>> tris;
  for (int i = 0; (i + 1) * c < n; ++i)
    for (int j = 0; j + 1 < c; ++j) {
      const int a = i * c + j, b = a + 1, d = a + c, e = d + 1;
      if (d < n && b < n) tris.push_back({a, b, d});
      if (e < n) tris.push_back({b, e, d});
    }
  mesh::Faces F(int64_t(tris.size()), 3);
  for (size_t t = 0; t < tris.size(); ++t)
    for (int k = 0; k < 3; ++k) F(int64_t(t), k) = tris[t][size_t(k)];
  return F;
}

inline Graph load_graph(int target) {
  mesh::Mesh m = mesh::read_mesh(std::string(MESHGRAD_SOURCE_DIR) + "/data/ict-face/neutral.obj");
  Graph g;
  if (target > m.V.rows()) {
    g.cheb = model::make_cheb_graph<float>(target, grid_faces(target));
    g.stand_in = true;
  } else if (target > 0 && target < m.V.rows()) {
    mesh::Decimation d = mesh::decimate_to_target(m.V, m.F, target);
    g.cheb = model::make_cheb_graph<float>(int(d.kept.size()), d.F);
    g.pos = mesh::apply_decimation(m.V, d);
    g.F = d.F;
  } else {
    g.cheb = model::make_cheb_graph<float>(int(m.V.rows()), m.F);
    g.pos = m.V;
    g.F = m.F;
  }
  g.V = g.cheb->vertices();
  return g;
}

// The model, a random normalised batch (values in the [-0.9, 0.9] range of the normalisation, docs/dr.md) and Ḡ.
struct Setup {
  model::ModelConfig cfg;
  model::TrainConfig train;
  std::unique_ptr<model::DrNet<float>> net;
  model::Batch<float> batch;
  ag::Tensor<float> mean;

  Setup(const Graph& g, int64_t B, model::ModelConfig c = {}, model::TrainConfig t = {},
        std::shared_ptr<const model::ComaGraphs<float>> coma = nullptr)
      : cfg(std::move(c)), train(std::move(t)) {
    net = std::make_unique<model::DrNet<float>>(cfg, g.cheb, train, std::move(coma));
    net->store().allocate();
    const int64_t V = g.V, d = cfg.feature_dim();
    ag::Rng rng(7);
    batch.G = ag::rand_uniform<float>({B, V, d}, -0.9f, 0.9f, rng);
    batch.G_id = ag::rand_uniform<float>({B, V, d}, -0.9f, 0.9f, rng);
    batch.G_exp = ag::rand_uniform<float>({B, V, d}, -0.9f, 0.9f, rng);
    batch.eps_id = ag::randn<float>({B, cfg.latent_id}, rng);
    batch.eps_exp = ag::randn<float>({B, cfg.latent_exp}, rng);
    ag::Tensor<float> one = ag::rand_uniform<float>({1, V, d}, -0.9f, 0.9f, rng);
    mean = ag::Tensor<float>({B, V, d});
    for (int64_t b = 0; b < B; ++b) std::copy(one.data(), one.data() + V * d, mean.data() + b * V * d);
  }
};

// The cases are the stages of the paper's model (models/net/model_config.hpp kStages).
inline model::Stage stage_of(const std::string& c, const char* program) {
  for (model::Stage s : model::stages(model::ModelConfig{}))
    if (c == model::stage_name(s)) return s;
  throw UsageError(msg(program, ": unknown case '", c, "' (expected id, exp, fusion, e2e or cheb)"));
}

// The stage's Adam, over the arena range [shard_begin, shard_end) (the whole arena by default).
inline nn::Adam<float> make_adam(Setup& s, model::Stage stage, int64_t shard_begin = 0, int64_t shard_end = -1) {
  nn::Adam<float> adam(s.net->store(), {1e-4, s.train.beta1, s.train.beta2, s.train.eps, 0.0}, shard_begin, shard_end);
  const std::string prefix = model::DrNet<float>::trainable_prefix(stage);
  if (!prefix.empty()) {
    adam.set_trainable("", false);
    adam.set_trainable(prefix, true);
  }
  return adam;
}

// The cheb case: one ChebConv fin -> fout (K = 3, per-channel bias) forward + backward, x needing a
// grad too, as inside a network; the loss is sum(y * w). No optimiser.
struct ChebCase {
  nn::ParamStore<float> store;
  ag::Rng rng{3};
  nn::ChebConv<float> conv;
  ag::Var<float> x;
  ag::Tensor<float> w;

  ChebCase(const Graph& g, int64_t B, int64_t fin, int64_t fout)
      : conv(store, "bench.cheb", g.cheb, fin, fout, 3, nn::BiasKind::PerChannel, rng) {
    store.allocate();
    x = ag::parameter(ag::randn<float>({B, g.V, fin}, rng));
    w = ag::randn<float>({B, g.V, fout}, rng);
  }
  void step() {
    store.zero_grad();
    x.zero_grad();
    ag::backward(ag::sum(ag::mul(conv(x), ag::constant(w))));
  }
};

// The coma case (COMA, Ranjan et al. 2018; models/net/coma.hpp) as COMA trains it: vertex positions
// (d = 3), ChebConv K = 6, filters 16, 16, 16, 32, latent 8, SGD with momentum 0.9, learning rate
// 8e-3, on the hierarchy of the graph's mesh, `levels` down-samplings by `factor`.
constexpr int kComaLevels = 4, kComaFactor = 4, kComaK = 6, kComaLatent = 8;
constexpr double kComaLr = 8e-3, kComaMomentum = 0.9;

struct Coma {
  model::ModelConfig cfg;
  mesh::MeshHierarchy hierarchy;
  std::shared_ptr<const model::ComaGraphs<float>> graphs;
  int levels_wanted = kComaLevels;  // levels() < this when the mesh is too small for all of them
  std::string fewer_levels_why;     // then: why the next level was not built
  int levels() const { return graphs->levels(); }
};

// The most down-samplings <= kComaLevels whose coarsest level keeps >= 4 vertices (build_hierarchy's
// floor: ceil(V / factor) per level) and that the decimater reaches; the filters are COMA's last
// `levels` widths then (3 levels: 16, 16, 32: the 32-wide coarsest level before the dense layer).
inline Coma make_coma(const Graph& g) {
  if (g.stand_in) throw UsageError("coma: the grid stand-in has no mesh to sample; use --vertices <= 9409");
  Coma c;
  int levels = 0;
  for (int64_t n = g.V; levels < kComaLevels && (n + kComaFactor - 1) / kComaFactor >= 4; ++levels)
    n = (n + kComaFactor - 1) / kComaFactor;
  if (levels < 1) throw UsageError(msg("coma: ", g.V, " vertices are too few for one down-sampling by ", kComaFactor));
  if (levels < kComaLevels) c.fewer_levels_why = msg("level ", levels + 1, " would keep fewer than 4 vertices");
  c.cfg.variant = model::Variant::Coma;
  c.cfg.features = model::FeatureKind::Euclidean;
  c.cfg.cheb_order = kComaK;
  c.cfg.latent_ae = kComaLatent;
  for (;; --levels) {
    const std::vector<int> all{16, 16, 16, 32};
    c.cfg.coma_filters.assign(all.end() - levels, all.end());
    c.cfg.sampling_factor = kComaFactor;
    try {
      c.hierarchy = mesh::build_hierarchy(g.pos, g.F, {kComaFactor, levels});
      break;
    } catch (const Error& e) {
      if (levels == 1) throw;
      c.fewer_levels_why = e.what();
    }
  }
  c.graphs = model::ComaGraphs<float>::from(c.hierarchy);
  return c;
}

// SGD with momentum over every parameter (COMA's optimiser), through the optimiser the trainer uses.
inline nn::Adam<float> make_sgd(Setup& s) {
  nn::AdamConfig oc{kComaLr, s.train.beta1, s.train.beta2, s.train.eps, 0.0};
  oc.rule = nn::OptimizerRule::Sgd;
  oc.momentum = kComaMomentum;
  return nn::Adam<float>(s.net->store(), oc);
}

}  // namespace mg::bench
