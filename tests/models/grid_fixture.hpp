#pragma once
// A tiny triangulated n x m grid (z = a smooth bump), for network tests that need a real mesh graph,
// and the small-channel model those tests build on it.
#include <cmath>

#include "mesh/types.hpp"
#include "models/net/model_config.hpp"

namespace mg::test {

inline mesh::Mesh grid_mesh(int n, int m) {
  mesh::Mesh g;
  g.V.resize(n * m, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) g.V.row(i * m + j) << i, j, 0.3 * std::sin(0.7 * i + 0.4 * j);
  g.F.resize(2 * (n - 1) * (m - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < m; ++j) {
      int a = i * m + j, b = a + 1, c = a + m, d = c + 1;
      g.F.row(f++) << a, c, b;
      g.F.row(f++) << b, c, d;
    }
  return g;
}

// The paper's topology with 2-5 channels: fast enough to gradient-check every parameter.
inline model::ModelConfig tiny_grid_model(bool fusion = true, model::FeatureKind kind = model::FeatureKind::DR) {
  model::ModelConfig c;
  c.features = kind;
  c.fusion = fusion;
  c.latent_id = 3;
  c.latent_exp = 2;
  c.enc_channels = {3};
  c.id_bottleneck = 2;
  c.exp_bottleneck = 1;
  c.hidden = 5;
  c.fusion_pre = {4};
  c.fusion_residual = 1;
  c.fusion_post = {3};
  return c;
}

}  // namespace mg::test
