#pragma once
// One vector register's worth of T, for the hand-written sparse kernels (cheb_kernels.cpp,
// pool.cpp): a GCC vector extension, so that accumulators that are values stay in registers across
// a row's non-zeros (a runtime-length array would live in memory). 64 bytes with AVX-512, else 32
// (AVX2): a 64-byte vector is two ymm registers there, and eight of them would take all sixteen and
// spill. Internal to those kernels' .cpp files: the vector type's size follows the build's flags.
namespace mg::nn::detail {

#ifdef __AVX512F__
inline constexpr int kVecBytes = 64;
#else
inline constexpr int kVecBytes = 32;
#endif
template <typename T>
struct Lanes {
  static constexpr int n = int(kVecBytes / sizeof(T));
  typedef T vec __attribute__((vector_size(kVecBytes)));
};
template <typename T>
using Vec = typename Lanes<T>::vec;

// Unaligned loads and stores (rows start at any multiple of F values).
template <typename X, typename T>
inline X load(const T* p) {
  X x;
  __builtin_memcpy(&x, p, sizeof x);
  return x;
}
template <typename X, typename T>
inline void store(T* p, const X& x) {
  __builtin_memcpy(p, &x, sizeof x);
}

}  // namespace mg::nn::detail
