#pragma once
// Loops over elements: serial below a size threshold (tiny tensors pay no OpenMP start-up),
// static OpenMP partitions above it. Reductions sum fixed-size blocks and then the block sums in
// order, so the result does not depend on the thread count.
#include <cstdint>
#include <utility>
#include <vector>

namespace mg::ag {

inline constexpr int64_t kParallelMin = 32768;  // elements; below this a loop stays serial
inline constexpr int64_t kReduceBlock = 4096;   // elements per partial sum

// f(i) for i in [0, n); each index written by exactly one iteration.
template <typename F>
inline void for_each_index(int64_t n, F&& f) {
  if (n < kParallelMin) {
    auto body = f;
    for (int64_t i = 0; i < n; ++i) body(i);
    return;
  }
#pragma omp parallel
  {
    // Each thread runs a private copy of the closure. Through the shared one (and with captures
    // by reference) every iteration reloads the captured pointers, since the stores might alias
    // them, and nothing vectorises (bench/README.md, "Private closure copies"). Callers therefore
    // capture by value ([=]).
    auto body = f;
#pragma omp for simd schedule(static)
    for (int64_t i = 0; i < n; ++i) body(i);
  }
}

// f(begin, end) over consecutive blocks of `block` indices covering [0, n), split across threads
// statically: a block's bounds depend only on n and block, never on the thread count.
template <typename F>
inline void for_each_block(int64_t n, int64_t block, F&& f) {
  const int64_t blocks = (n + block - 1) / block;
  auto range = [=](int64_t b) {
    return std::pair<int64_t, int64_t>(b * block, (b + 1) * block < n ? (b + 1) * block : n);
  };
  if (n < kParallelMin) {
    for (int64_t b = 0; b < blocks; ++b) f(range(b).first, range(b).second);
    return;
  }
#pragma omp parallel
  {
    auto body = f;  // a private copy, as in for_each_index
#pragma omp for schedule(static)
    for (int64_t b = 0; b < blocks; ++b) body(range(b).first, range(b).second);
  }
}

// sum_i f(i) in double, in a thread-count independent order.
template <typename F>
inline double reduce_sum(int64_t n, F&& f) {
  const int64_t blocks = (n + kReduceBlock - 1) / kReduceBlock;
  auto block_sum = [=](int64_t b) {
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
#pragma omp parallel
  {
    auto sum_block = block_sum;  // a private copy, as in for_each_index
#pragma omp for schedule(static)
    for (int64_t b = 0; b < blocks; ++b) partial[size_t(b)] = sum_block(b);
  }
  double s = 0;
  for (double p : partial) s += p;
  return s;
}

}  // namespace mg::ag
