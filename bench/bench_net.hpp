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
#include "models/net/cheb_graph.hpp"
#include "models/net/dr_net.hpp"

namespace mg::bench {

// The face graph: the ICT neutral, or its decimation to about `target` vertices.
struct Graph {
  std::shared_ptr<const nn::ChebGraph<float>> cheb;
  int64_t V = 0;
  bool stand_in = false;  // a triangulated grid (a `target` above the ICT face's vertex count)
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
  } else {
    g.cheb = model::make_cheb_graph<float>(int(m.V.rows()), m.F);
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

  Setup(const Graph& g, int64_t B, model::ModelConfig c = {}, model::TrainConfig t = {})
      : cfg(std::move(c)), train(std::move(t)) {
    net = std::make_unique<model::DrNet<float>>(cfg, g.cheb, train);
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

}  // namespace mg::bench
