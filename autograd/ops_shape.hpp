#pragma once
// Ops that move elements without arithmetic: reshape, concat and slice along an axis.
// A tensor seen around `axis` is [outer, len, inner] (outer = product of the dims before it,
// inner = product of the dims after it), so concat and slice copy contiguous runs of len * inner.
#include <algorithm>
#include <cstring>

#include "autograd/ops_elementwise.hpp"

namespace mg::ag {

namespace detail {
inline int normalise_axis(const char* op, int axis, const Shape& s) {
  int d = int(s.size());
  int a = axis < 0 ? axis + d : axis;
  if (a < 0 || a >= d) throw Error(msg(op, ": axis ", axis, " out of range for shape ", shape_str(s)));
  return a;
}
inline int64_t prod(const Shape& s, size_t from, size_t to) {
  int64_t p = 1;
  for (size_t i = from; i < to; ++i) p *= s[i];
  return p;
}
}  // namespace detail

// Same elements, new shape; one dim may be -1 (inferred).  Backward: gx += gy read flat.
template <typename T>
Var<T> reshape(const Var<T>& x, Shape shape) {
  detail::check_defined("reshape", x);
  int infer = -1;
  int64_t known = 1;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] == -1 && infer < 0) infer = int(i);
    else if (shape[i] < 0)
      throw Error(msg("reshape: bad target shape ", shape_str(shape), " for ", shape_str(x.shape())));
    else known *= shape[i];
  }
  const int64_t n = x.value().numel();
  if (infer >= 0) {
    if (known == 0 || n % known != 0)
      throw Error(msg("reshape: shapes ", shape_str(x.shape()), " and ", shape_str(shape), " have different numel"));
    shape[size_t(infer)] = n / known;
  }
  if (checked_numel(shape, "reshape") != n)
    throw Error(msg("reshape: shapes ", shape_str(x.shape()), " and ", shape_str(shape), " have different numel"));
  Tensor<T> y = x.value().clone();
  y.reshape_inplace(std::move(shape));
  return make_result("reshape", std::move(y), {x}, [](Node<T>& n) {
    const T* g = n.grad.data();
    T* gx = n.grad_in(0)->data();
    for_each_index(n.value.numel(), [=](int64_t i) { gx[i] += g[i]; });
  });
}

// Joins along `axis`; every other dim must agree.  Backward: each input gets its run of gy.
template <typename T>
Var<T> concat(const std::vector<Var<T>>& xs, int axis) {
  if (xs.empty()) throw Error("concat: no inputs");
  for (auto& x : xs) detail::check_defined("concat", x);
  const Shape& s0 = xs[0].shape();
  const int a = detail::normalise_axis("concat", axis, s0);
  Shape out = s0;
  out[size_t(a)] = 0;
  std::vector<int64_t> lens;
  for (auto& x : xs) {
    const Shape& s = x.shape();
    bool ok = s.size() == s0.size();
    for (size_t i = 0; ok && i < s.size(); ++i) ok = int(i) == a || s[i] == s0[i];
    if (!ok) throw Error(msg("concat: shapes ", shape_str(s0), " and ", shape_str(s), " differ off axis ", a));
    lens.push_back(s[size_t(a)]);
    out[size_t(a)] += s[size_t(a)];
  }
  const int64_t outer = detail::prod(s0, 0, size_t(a)), inner = detail::prod(s0, size_t(a) + 1, s0.size());
  const int64_t row = out[size_t(a)] * inner;  // elements of one outer index in the result
  auto y = Tensor<T>::uninit(out);
  int64_t off = 0;
  for (size_t k = 0; k < xs.size(); ++k) {
    const int64_t run = lens[k] * inner;
    const T* src = xs[k].value().data();
    for (int64_t o = 0; o < outer; ++o) std::copy(src + o * run, src + (o + 1) * run, y.data() + o * row + off);
    off += run;
  }
  return make_result("concat", std::move(y), xs, [=](Node<T>& n) {
    int64_t off = 0;
    for (size_t k = 0; k < lens.size(); ++k) {
      const int64_t run = lens[k] * inner;
      if (Tensor<T>* gx = n.grad_in(k))
        for (int64_t o = 0; o < outer; ++o) {
          const T* g = n.grad.data() + o * row + off;
          T* d = gx->data() + o * run;
          for (int64_t i = 0; i < run; ++i) d[i] += g[i];
        }
      off += run;
    }
  });
}

// Indices [start, start + length) along `axis`.  Backward: gy is added into that window of gx.
template <typename T>
Var<T> slice(const Var<T>& x, int axis, int64_t start, int64_t length) {
  detail::check_defined("slice", x);
  const Shape& s = x.shape();
  const int a = detail::normalise_axis("slice", axis, s);
  if (start < 0 || length < 0 || start + length > s[size_t(a)])
    throw Error(
        msg("slice: window [", start, ", ", start + length, ") out of range for axis ", a, " of shape ", shape_str(s)));
  Shape out = s;
  out[size_t(a)] = length;
  const int64_t outer = detail::prod(s, 0, size_t(a)), inner = detail::prod(s, size_t(a) + 1, s.size());
  const int64_t row = s[size_t(a)] * inner, run = length * inner, off = start * inner;
  auto y = Tensor<T>::uninit(out);
  const T* src = x.value().data();
  for (int64_t o = 0; o < outer; ++o) std::copy(src + o * row + off, src + o * row + off + run, y.data() + o * run);
  return make_result("slice", std::move(y), {x}, [=](Node<T>& n) {
    T* gx = n.grad_in(0)->data();
    for (int64_t o = 0; o < outer; ++o) {
      const T* g = n.grad.data() + o * run;
      T* d = gx + o * row + off;
      for (int64_t i = 0; i < run; ++i) d[i] += g[i];
    }
  });
}

}  // namespace mg::ag
