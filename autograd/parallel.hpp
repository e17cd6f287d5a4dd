#pragma once
// Loops over elements: serial below a size threshold (tiny tensors pay no OpenMP start-up),
// static OpenMP partitions above it. Reductions sum fixed-size blocks and then the block sums in
// order, so the result does not depend on the thread count.
#include <cstdint>
#include <vector>

namespace mg::ag {

inline constexpr int64_t kParallelMin = 32768;  // elements; below this a loop stays serial
inline constexpr int64_t kReduceBlock = 4096;   // elements per partial sum

// f(i) for i in [0, n); each index written by exactly one iteration.
template <typename F>
inline void for_each_index(int64_t n, F&& f) {
  if (n < kParallelMin) {
    for (int64_t i = 0; i < n; ++i) f(i);
    return;
  }
#pragma omp parallel for simd schedule(static)
  for (int64_t i = 0; i < n; ++i) f(i);
}

// sum_i f(i) in double, in a thread-count independent order.
template <typename F>
inline double reduce_sum(int64_t n, F&& f) {
  const int64_t blocks = (n + kReduceBlock - 1) / kReduceBlock;
  auto block_sum = [&](int64_t b) {
    double s = 0;
    const int64_t end = (b + 1) * kReduceBlock < n ? (b + 1) * kReduceBlock : n;
    for (int64_t i = b * kReduceBlock; i < end; ++i) s += double(f(i));
    return s;
  };
  if (n < kParallelMin) {
    double s = 0;
    for (int64_t b = 0; b < blocks; ++b) s += block_sum(b);
    return s;
  }
  std::vector<double> partial(size_t(blocks), 0.0);
#pragma omp parallel for schedule(static)
  for (int64_t b = 0; b < blocks; ++b) partial[size_t(b)] = block_sum(b);
  double s = 0;
  for (double p : partial) s += p;
  return s;
}

}  // namespace mg::ag
