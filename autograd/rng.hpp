#pragma once
// A deterministic random generator: xoshiro256** seeded through splitmix64, uniform doubles from
// the top 53 bits, normals by Box-Muller. No std::*_distribution, whose output differs between
// standard libraries, so a seed gives the same numbers everywhere.
#include <cmath>
#include <cstdint>

#include "autograd/tensor.hpp"

namespace mg::ag {

class Rng {
 public:
  explicit Rng(uint64_t seed) {
    uint64_t x = seed;
    for (auto& w : s_) w = splitmix64(x);
  }

  uint64_t next_u64() {
    const uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  double uniform() { return double(next_u64() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  // Box-Muller gives two normals per pair of uniforms; the second is kept for the next call.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - uniform();  // (0, 1]: log stays finite
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double theta = 6.283185307179586476925286766559 * u2;
    spare_ = r * std::sin(theta);
    has_spare_ = true;
    return r * std::cos(theta);
  }

  // An independent generator for sub-task `stream` (e.g. one per epoch or per worker), derived
  // from this one's state without advancing it.
  Rng split(uint64_t stream) const {
    uint64_t x = s_[0] ^ rotl(s_[1], 13) ^ rotl(s_[2], 29) ^ rotl(s_[3], 43);
    uint64_t y = stream + 0x632be59bd9b4e019ULL;
    return Rng(splitmix64(x) ^ splitmix64(y));
  }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static uint64_t splitmix64(uint64_t& x) {
    uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  uint64_t s_[4];
  double spare_ = 0;
  bool has_spare_ = false;
};

// Elements drawn in row-major order, so a tensor's content depends only on the seed and shape.
template <typename T>
Tensor<T> randn(Shape shape, Rng& rng) {
  auto t = Tensor<T>::uninit(std::move(shape));
  for (int64_t i = 0; i < t.numel(); ++i) t[i] = T(rng.normal());
  return t;
}

template <typename T>
Tensor<T> rand_uniform(Shape shape, T lo, T hi, Rng& rng) {
  auto t = Tensor<T>::uninit(std::move(shape));
  for (int64_t i = 0; i < t.numel(); ++i) t[i] = T(rng.uniform(double(lo), double(hi)));
  return t;
}

}  // namespace mg::ag
