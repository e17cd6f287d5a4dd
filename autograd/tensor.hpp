#pragma once
// Tensor<T>: a dense, row-major, contiguous array of 0..4 dimensions.
//
// Storage is either owned (64-byte aligned, so Eigen and `omp simd` loops get aligned rows) or a
// non-owning view into memory owned elsewhere (a parameter arena). Copies follow std::vector:
// copying an owning tensor copies its elements; copying a view copies the pointer (a view stays a
// view of the same memory). clone() is always a deep, owning copy. Moves are free.
// GCC 12 flags Eigen's AVX-512 transposes (_mm512_undefined_pd) as maybe-uninitialized under
// -march=native; the warning is a known false positive inside the compiler's own intrinsics.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <Eigen/Dense>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "autograd/block_cache.hpp"
#include "autograd/base/error.hpp"
#include "autograd/parallel.hpp"

namespace mg::ag {

using Shape = std::vector<int64_t>;
template <typename T>
using RowMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

inline std::string shape_str(const Shape& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

// Throws unless the shape has 0..4 non-negative dims; returns the element count.
inline int64_t checked_numel(const Shape& s, const char* what = "tensor") {
  if (s.size() > 4) throw Error(msg(what, ": shape ", shape_str(s), " has ", s.size(), " dims (at most 4)"));
  int64_t n = 1;
  for (int64_t d : s) {
    if (d < 0) throw Error(msg(what, ": shape ", shape_str(s), " has a negative dim"));
    n *= d;
  }
  return n;
}

template <typename T>
class Tensor {
 public:
  static constexpr size_t kAlign = 64;

  Tensor() : shape_{0} {}
  explicit Tensor(Shape shape) : shape_(std::move(shape)), numel_(checked_numel(shape_)) {
    allocate();
    fill(T(0));
  }
  Tensor(Shape shape, T value) : shape_(std::move(shape)), numel_(checked_numel(shape_)) {
    allocate();
    fill(value);
  }
  static Tensor from(Shape shape, std::vector<T> values) {
    int64_t n = checked_numel(shape, "Tensor::from");
    if (n != int64_t(values.size()))
      throw Error(msg("Tensor::from: shape ", shape_str(shape), " needs ", n, " values, got ", values.size()));
    Tensor t(std::move(shape), T(0));
    std::copy(values.begin(), values.end(), t.data_);
    return t;
  }
  // Owning storage left uninitialised: for results every element of which is written next.
  static Tensor uninit(Shape shape) {
    Tensor t;
    t.shape_ = std::move(shape);
    t.numel_ = checked_numel(t.shape_);
    t.allocate();
    return t;
  }
  // Non-owning: `data` must outlive the view and hold numel(shape) elements.
  static Tensor view(T* data, Shape shape) {
    Tensor t;
    t.shape_ = std::move(shape);
    t.numel_ = checked_numel(t.shape_, "Tensor::view");
    if (!data && t.numel_) throw Error("Tensor::view: null data for a non-empty shape");
    t.data_ = data;
    t.owning_ = false;
    return t;
  }

  Tensor(const Tensor& o) : shape_(o.shape_), numel_(o.numel_), owning_(o.owning_) {
    if (!o.owning_) {
      data_ = o.data_;
      return;
    }
    allocate();
    std::copy(o.data_, o.data_ + numel_, data_);
  }
  Tensor(Tensor&& o) noexcept
      : shape_(std::move(o.shape_)), numel_(o.numel_), data_(o.data_), owning_(o.owning_), cached_(o.cached_) {
    o.reset_empty();
  }
  Tensor& operator=(const Tensor& o) {
    if (this != &o) *this = Tensor(o);
    return *this;
  }
  Tensor& operator=(Tensor&& o) noexcept {
    if (this == &o) return *this;
    release();
    shape_ = std::move(o.shape_);
    numel_ = o.numel_;
    data_ = o.data_;
    owning_ = o.owning_;
    cached_ = o.cached_;
    o.reset_empty();
    return *this;
  }
  ~Tensor() { release(); }

  const Shape& shape() const { return shape_; }
  int dim() const { return int(shape_.size()); }
  int64_t size(int axis) const {
    int a = axis < 0 ? axis + dim() : axis;
    if (a < 0 || a >= dim())
      throw Error(msg("Tensor::size: axis ", axis, " out of range for shape ", shape_str(shape_)));
    return shape_[size_t(a)];
  }
  int64_t numel() const { return numel_; }
  T* data() { return data_; }
  const T* data() const { return data_; }
  T& operator[](int64_t i) { return data_[i]; }
  const T& operator[](int64_t i) const { return data_[i]; }
  bool is_view() const { return !owning_; }

  Tensor clone() const {
    Tensor t = uninit(shape_);
    const T* src = data_;
    T* dst = t.data_;
    for_each_index(numel_, [=](int64_t i) { dst[i] = src[i]; });
    return t;
  }
  // One core cannot saturate the memory bus, and a step zeroes hundreds of MB of gradients (the
  // arena and every activation gradient): for_each_index gives each thread one slab of a large
  // buffer (bench/README.md, "Parallel fill").
  void fill(T v) {
    T* p = data_;
    for_each_index(numel_, [=](int64_t i) { p[i] = v; });
  }
  void zero() { fill(T(0)); }

  // Same elements under another shape (a view stays a view); -1 is not resolved here.
  void reshape_inplace(Shape s) {
    if (checked_numel(s, "Tensor::reshape_inplace") != numel_)
      throw Error(msg("Tensor::reshape_inplace: ", shape_str(shape_), " to ", shape_str(s), " changes numel"));
    shape_ = std::move(s);
  }

  Eigen::Map<RowMatrix<T>> mat(int64_t rows, int64_t cols) {
    check_mat(rows, cols);
    return Eigen::Map<RowMatrix<T>>(data_, rows, cols);
  }
  Eigen::Map<const RowMatrix<T>> mat(int64_t rows, int64_t cols) const {
    check_mat(rows, cols);
    return Eigen::Map<const RowMatrix<T>>(data_, rows, cols);
  }
  // rows = product of the leading dims, cols = the last dim (a scalar is 1 x 1).
  Eigen::Map<RowMatrix<T>> mat() { return mat(lead(), last()); }
  Eigen::Map<const RowMatrix<T>> mat() const { return mat(lead(), last()); }
  // All elements as one column (handy for elementwise Eigen expressions).
  Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>> vec() { return {data_, numel_}; }
  Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>> vec() const { return {data_, numel_}; }

  template <typename U>
  Tensor<U> cast() const {
    Tensor<U> t(shape_, U(0));
    for (int64_t i = 0; i < numel_; ++i) t[i] = static_cast<U>(data_[i]);
    return t;
  }

 private:
  int64_t last() const { return shape_.empty() ? 1 : shape_.back(); }
  int64_t lead() const {
    int64_t r = 1;
    for (size_t i = 0; i + 1 < shape_.size(); ++i) r *= shape_[i];
    return r;
  }
  void check_mat(int64_t rows, int64_t cols) const {
    if (rows < 0 || cols < 0 || rows * cols != numel_)
      throw Error(msg("Tensor::mat: ", rows, " x ", cols, " does not match shape ", shape_str(shape_)));
  }
  // Large buffers come from the BlockCache (reused across steps, huge-page backed); the rest from new.
  // The buffer remembers where it came from: a program that mixes translation units built with and
  // without AddressSanitizer (a sanitized library, a user's plain build) disagrees on cached_size,
  // and a buffer must go back to the allocator that gave it.
  void allocate() {
    owning_ = true;
    const size_t bytes = sizeof(T) * size_t(numel_);
    cached_ = numel_ && BlockCache::cached_size(bytes);
    if (!numel_) data_ = nullptr;
    else if (cached_) data_ = static_cast<T*>(BlockCache::instance().acquire(bytes));
    else data_ = static_cast<T*>(::operator new(bytes, std::align_val_t(kAlign)));
  }
  void release() {
    if (owning_ && data_) {
      if (cached_) BlockCache::instance().release(data_);
      else ::operator delete(data_, std::align_val_t(kAlign));
    }
    data_ = nullptr;
    cached_ = false;
  }
  void reset_empty() {
    shape_ = Shape{0};
    numel_ = 0;
    data_ = nullptr;
    owning_ = true;
    cached_ = false;
  }

  Shape shape_;
  int64_t numel_ = 0;
  T* data_ = nullptr;
  bool owning_ = true;
  bool cached_ = false;  // data_ is a BlockCache block
};

}  // namespace mg::ag
