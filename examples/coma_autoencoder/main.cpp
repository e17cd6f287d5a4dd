// COMA (Ranjan et al. 2018) on the embedded ICT face, as a user of the installed library writes it:
// decimate the face to 1000 vertices, build the mesh hierarchy (factor 4; three levels, 1000 -> 250 ->
// 63 -> 17, as many as the face's four boundary loops allow at this size), make random faces from the
// ICT model's identity and expression modes, and train the autoencoder with SGD + momentum.
//   coma_autoencoder ICT_DIR [steps]
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "layers/adam.hpp"
#include "layers/losses.hpp"
#include "mesh/decimate.hpp"
#include "mesh/sampling.hpp"
#include "models/data/ict_model.hpp"
#include "models/net/coma.hpp"

using namespace mg;

int run(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: coma_autoencoder ICT_DIR [steps]\n");
    return 2;
  }
  const int steps = argc > 2 ? std::atoi(argv[2]) : 60;
  const data::IctModel ict = data::load_ict_model(argv[1]);
  const mesh::Decimation dec = mesh::decimate_to_target(ict.neutral.V, ict.neutral.F, 1000);
  const mesh::Vertices ref = mesh::apply_decimation(ict.neutral.V, dec);
  const mesh::MeshHierarchy h = mesh::build_hierarchy(ref, dec.F, {4, 3});
  for (const auto& level : h.levels) std::printf("level: %lld vertices\n", (long long)level.V.rows());

  // 64 faces: 8 identity modes and 4 expressions with random weights, centred on the neutral (cm).
  const int64_t n = 64, V = ref.rows();
  ag::Rng rng(7);
  ag::Tensor<float> faces({n, V, 3});
  for (int64_t b = 0; b < n; ++b) {
    mesh::Vertices x = mesh::Vertices::Zero(V, 3);
    for (int k = 0; k < 8; ++k) x += rng.normal() * mesh::apply_decimation(ict.identity[size_t(k)], dec);
    for (int e = 0; e < 4; ++e) x += rng.uniform() * mesh::apply_decimation(ict.expression[size_t(e)], dec);
    for (int64_t i = 0; i < V * 3; ++i) faces[b * V * 3 + i] = float(x(i / 3, i % 3));
  }

  nn::ParamStore<float> store;
  ag::Rng init(1);
  model::Coma<float> coma(store, "ae", model::ComaGraphs<float>::from(h), 3, {16, 16, 32}, 6, 8, init);
  nn::AdamConfig cfg;  // the one optimiser class: Adam or, as COMA trains, SGD with momentum
  cfg.rule = nn::OptimizerRule::Sgd;
  cfg.lr = 0.05;
  cfg.momentum = 0.9;
  nn::Adam<float> sgd(store, cfg);
  float first = 0, last = 0;
  for (int s = 0; s < steps; ++s) {
    store.zero_grad();
    auto x = ag::constant(faces);
    ag::Var<float> loss = nn::l1(coma.decode(coma.encode(x)), x);  // L1 on the vertices, in cm
    last = loss.value()[0];
    if (s == 0) first = last;
    ag::backward(loss);
    sgd.step();
  }
  std::printf("COMA on %lld vertices, %lld parameters: L1 %.4f -> %.4f cm in %d SGD steps\n", (long long)V,
              (long long)store.num_parameters(), first, last, steps);
  if (!(last < 0.5f * first)) {
    std::fprintf(stderr, "coma_autoencoder: the loss did not halve\n");
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // mg::Error and mg::UsageError name the file and what was wrong
    std::fprintf(stderr, "coma_autoencoder: %s\n", e.what());
    return 1;
  }
}
