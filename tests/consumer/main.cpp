// A research program built against an installed meshgrad with the compiler's default flags (no
// -march): it reads the ICT neutral, decimates it, and trains two ChebConv layers with Adam for a
// few steps. Eigen matrices made in the library (the mesh read_mesh returns, the decimation's
// faces) are freed here and tensors' buffers cross both ways, so the program and the library must
// agree on Eigen's alignment, which the exported targets fix (cmake/MeshgradLayer.cmake).
#include <cmath>
#include <cstdio>

#include "layers/adam.hpp"
#include "layers/cheb_conv.hpp"
#include "layers/losses.hpp"
#include "mesh/decimate.hpp"
#include "mesh/io.hpp"
#include "models/net/cheb_graph.hpp"

using namespace mg;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer MESH\n");
    return 2;
  }
  const mesh::Mesh full = mesh::read_mesh(argv[1]);
  const mesh::Decimation d = mesh::decimate_to_target(full.V, full.F, 1000);
  const mesh::Vertices V = mesh::apply_decimation(full.V, d);
  const int64_t n = V.rows();
  auto graph = model::make_cheb_graph<float>(int(n), d.F);

  // Input: the positions, centred and scaled to unit extent; target: the same face bent along z.
  const Eigen::RowVector3d centre = V.colwise().mean();
  const double extent = (V.rowwise() - centre).cwiseAbs().maxCoeff();
  ag::Tensor<float> x({1, n, 3}), y({1, n, 3});
  for (int64_t v = 0; v < n; ++v)
    for (int c = 0; c < 3; ++c) {
      x[v * 3 + c] = float((V(v, c) - centre(c)) / extent);
      y[v * 3 + c] = x[v * 3 + c] + (c == 2 ? 0.3f * std::sin(3.f * x[v * 3]) : 0.f);
    }

  nn::ParamStore<float> store;
  ag::Rng rng(1);
  nn::ChebConv<float> c1(store, "c1", graph, 3, 16, 3, nn::BiasKind::PerChannel, rng);
  nn::ChebConv<float> c2(store, "c2", graph, 16, 3, 3, nn::BiasKind::PerChannel, rng);
  nn::AdamConfig cfg;
  cfg.lr = 1e-2;
  nn::Adam<float> adam(store, cfg);
  float first = 0, last = 0;
  for (int step = 0; step < 40; ++step) {
    store.zero_grad();
    ag::Var<float> loss = nn::l1(c2(c1(ag::constant(x), nn::Activation::LeakyRelu)), ag::constant(y));
    last = loss.value()[0];
    if (step == 0) first = last;
    ag::backward(loss);
    adam.step();
  }
  std::printf("meshgrad consumer: %lld of %lld vertices, L1 %.3f -> %.3f in 40 Adam steps\n", (long long)n,
              (long long)full.V.rows(), first, last);
  if (!(last < 0.5f * first)) {
    std::fprintf(stderr, "meshgrad consumer: the loss did not halve\n");
    return 1;
  }
  return 0;
}
