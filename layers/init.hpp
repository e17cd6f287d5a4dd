#pragma once
// Initialisation: Glorot-uniform weights (Glorot & Bengio 2010), zero biases, from a seeded ag::Rng,
// so that a seed fixes every initial parameter on every platform.
#include <cmath>

#include "autograd/autograd.hpp"

namespace mg::nn {

// U(-a, a), a = sqrt(6 / (fan_in + fan_out)), elements drawn in row-major order.
template <typename T>
ag::Tensor<T> glorot_uniform(ag::Shape shape, int64_t fan_in, int64_t fan_out, ag::Rng& rng) {
  if (fan_in <= 0 || fan_out <= 0)
    throw Error(msg("glorot_uniform: fan_in ", fan_in, " and fan_out ", fan_out, " must be positive"));
  const double a = std::sqrt(6.0 / double(fan_in + fan_out));
  return ag::rand_uniform<T>(std::move(shape), T(-a), T(a), rng);
}

template <typename T>
ag::Tensor<T> zeros(ag::Shape shape) {
  return ag::Tensor<T>(std::move(shape));
}

}  // namespace mg::nn
