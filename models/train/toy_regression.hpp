#pragma once
// The engine's toy demo: a 1 -> H -> H -> 1 tanh MLP fitted to y = sin(3x) + noise, x ~ U[-1, 1],
// by full-batch Adam on the mean squared error, entirely through autograd/ (float32).
// This is the job scripts/demo.sh runs until the face model lands; `meshgrad toy` wraps it.
#include <cstdint>
#include <functional>
#include <vector>

namespace mg::model {

struct ToyOptions {
  int64_t steps = 2000;   // Adam steps (one per full pass over the samples)
  uint64_t seed = 1;      // data, noise and initial weights
  int64_t samples = 256;  // training points
  int64_t hidden = 32;    // width of both hidden layers
  double noise = 0.05;    // std of the Gaussian noise added to the targets
  double lr = 0.01;       // Adam step size
};

struct ToyResult {
  std::vector<double> loss;  // training MSE at each step, before that step's update: loss[0] is the untrained net
  double final_loss = 0;     // training MSE after the last update
  double test_mse_untrained = 0, test_mse_trained = 0;  // against noise-free sin(3x) on 201 grid points
  double seconds = 0;
};

// on_step(step, loss) is called after every step (for a progress line); may be empty.
// Throws mg::UsageError on a non-positive steps / samples / hidden.
ToyResult train_toy(const ToyOptions& o, const std::function<void(int64_t, double)>& on_step = nullptr);

}  // namespace mg::model
