#pragma once
// The random numbers of the data pipeline (synth identity weights, extra recipes, augmentation
// coefficients, batch shuffles), on top of mg::ag::Rng (xoshiro256**, Box–Muller normals: the
// same numbers on every machine). Streams are derived from (seed, purpose, index) instead of being
// drawn sequentially, so a parallel loop over items, or an epoch resumed after a restart, sees the
// same numbers whatever the thread count or history.
#include <cstdint>
#include <utility>
#include <vector>

#include "autograd/rng.hpp"

namespace mg::data {

// Purposes (the first split of the seed); never renumber: files on disk depend on them.
enum class Stream : uint64_t {
  SynthIdentity = 1,
  SynthRecipe = 2,
  Augment = 3,
  Shuffle = 4,
  SynthIntensity = 5,
  SynthFrame = 6,  // synth --layout coma: the per-frame jitter of (subject, sequence)
};

class DataRng {
 public:
  static DataRng stream(uint64_t seed, Stream purpose, uint64_t index) {
    return DataRng(ag::Rng(seed).split(uint64_t(purpose)).split(index));
  }
  // A stream keyed by two indices, e.g. (identity, expression).
  static DataRng stream(uint64_t seed, Stream purpose, uint64_t index, uint64_t index2) {
    return DataRng(ag::Rng(seed).split(uint64_t(purpose)).split(index).split(index2));
  }

  double uniform() { return r_.uniform(); }
  double uniform(double lo, double hi) { return r_.uniform(lo, hi); }
  double normal() { return r_.normal(); }
  // Uniform integer in [0, n), n > 0, by rejection so that every value is equally likely.
  uint64_t below(uint64_t n) {
    const uint64_t limit = ~uint64_t(0) - (~uint64_t(0) % n);
    uint64_t x;
    do x = r_.next_u64();
    while (x >= limit);
    return x % n;
  }
  // Fisher–Yates.
  template <typename T>
  void shuffle(std::vector<T>& v) {
    for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[below(i)]);
  }

 private:
  explicit DataRng(ag::Rng r) : r_(r) {}
  ag::Rng r_;
};

}  // namespace mg::data
