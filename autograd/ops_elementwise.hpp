#pragma once
// Elementwise ops: add, sub, mul, scale, add_scalar, abs, square, exp, log, tanh, sigmoid,
// leaky_relu. Each is y_i = f(x_i) (or f(a_i, b_i) on equal shapes); backward adds
// grad_y_i * df/dx_i into each input's grad.
#include <cmath>
#include <type_traits>

#include "autograd/parallel.hpp"
#include "autograd/tape.hpp"  // and, through tensor.hpp, Eigen

namespace mg::ag {

namespace detail {
template <typename T>
void check_defined(const char* op, const Var<T>& x) {
  if (!x.defined()) throw Error(msg(op, ": input is a null Var"));
}
template <typename T>
void check_same_shape(const char* op, const Var<T>& a, const Var<T>& b) {
  check_defined(op, a);
  check_defined(op, b);
  if (a.shape() != b.shape())
    throw Error(msg(op, ": shapes ", shape_str(a.shape()), " and ", shape_str(b.shape()), " differ"));
}

// d[i] = term(i) for a grad just allocated by grad_in_for_write (fresh), else d[i] += term(i).
template <typename T, typename Term>
void write_or_add(T* d, bool fresh, int64_t n, Term term) {
  if (fresh) for_each_index(n, [=](int64_t i) { d[i] = term(i); });
  else for_each_index(n, [=](int64_t i) { d[i] += term(i); });
}

// y = forward(x) over the whole tensor (forward(x, y, n) writes y[0..n)); backward:
// gx += gy * dfdx(x, y), one element at a time.
template <typename T, typename Fwd, typename D>
Var<T> unary_from(const char* op, const Var<T>& x, Fwd forward, D dfdx) {
  check_defined(op, x);
  const Tensor<T>& xv = x.value();
  auto y = Tensor<T>::uninit(xv.shape());
  forward(xv.data(), y.data(), xv.numel());
  return make_result(op, std::move(y), {x}, [dfdx](Node<T>& n) {
    const T *xp = n.in(0).data(), *yp = n.value.data(), *g = n.grad.data();
    bool fresh = false;
    T* gx = n.grad_in_for_write(0, &fresh)->data();
    write_or_add(gx, fresh, n.value.numel(), [=](int64_t i) { return g[i] * dfdx(xp[i], yp[i]); });
  });
}

// y = f(x), f seeing one element at a time; backward as unary_from.
template <typename T, typename F, typename D>
Var<T> unary(const char* op, const Var<T>& x, F f, D dfdx) {
  auto forward = [f](const T* xp, T* yp, int64_t n) { for_each_index(n, [=](int64_t i) { yp[i] = f(xp[i]); }); };
  return unary_from(op, x, forward, dfdx);
}

// tanh over n floats by Eigen's vectorised rational approximation (a few ulp; std::tanh is scalar
// and dominated the decoders' output pass: bench/README.md, "tanh"), a block at a time; NaN is
// passed through explicitly, whatever the approximation's clamps do with it.
inline void tanh_float(const float* x, float* y, int64_t n) {
  for_each_block(n, kReduceBlock, [=](int64_t b, int64_t e) {
    Eigen::Map<Eigen::ArrayXf>(y + b, e - b) = Eigen::Map<const Eigen::ArrayXf>(x + b, e - b).tanh();
    for (int64_t i = b; i < e; ++i)
      if (x[i] != x[i]) y[i] = x[i];
  });
}

// y = f(a, b); backward: ga += gy * dfda(a, b), gb += gy * dfdb(a, b).
template <typename T, typename F, typename DA, typename DB>
Var<T> binary(const char* op, const Var<T>& a, const Var<T>& b, F f, DA dfda, DB dfdb) {
  check_same_shape(op, a, b);
  const T *ap = a.value().data(), *bp = b.value().data();
  auto y = Tensor<T>::uninit(a.shape());
  T* yp = y.data();
  for_each_index(y.numel(), [=](int64_t i) { yp[i] = f(ap[i], bp[i]); });
  return make_result(op, std::move(y), {a, b}, [dfda, dfdb](Node<T>& n) {
    const T *ap = n.in(0).data(), *bp = n.in(1).data(), *g = n.grad.data();
    const int64_t count = n.value.numel();
    bool fresh = false;  // per input, so that a value used as both operands gets both terms
    if (Tensor<T>* ga = n.grad_in_for_write(0, &fresh))
      write_or_add(ga->data(), fresh, count, [=](int64_t i) { return g[i] * dfda(ap[i], bp[i]); });
    if (Tensor<T>* gb = n.grad_in_for_write(1, &fresh))
      write_or_add(gb->data(), fresh, count, [=](int64_t i) { return g[i] * dfdb(ap[i], bp[i]); });
  });
}

template <typename T>
T sign(T v) {
  return T((v > 0) - (v < 0));
}
}  // namespace detail

// The table of ops, one (f, df) pair a line; clang-format would break each call after its name.
// clang-format off
template <typename T>
Var<T> add(const Var<T>& a, const Var<T>& b) {
  return detail::binary("add", a, b, [](T x, T y) { return x + y; }, [](T, T) { return T(1); }, [](T, T) { return T(1); });
}

template <typename T>
Var<T> sub(const Var<T>& a, const Var<T>& b) {
  return detail::binary("sub", a, b, [](T x, T y) { return x - y; }, [](T, T) { return T(1); }, [](T, T) { return T(-1); });
}

template <typename T>
Var<T> mul(const Var<T>& a, const Var<T>& b) {
  return detail::binary("mul", a, b, [](T x, T y) { return x * y; }, [](T, T y) { return y; }, [](T x, T) { return x; });
}

template <typename T>
Var<T> scale(const Var<T>& a, typename Var<T>::scalar_type s) {
  return detail::unary("scale", a, [s](T x) { return s * x; }, [s](T, T) { return s; });
}

template <typename T>
Var<T> add_scalar(const Var<T>& a, typename Var<T>::scalar_type s) {
  return detail::unary("add_scalar", a, [s](T x) { return x + s; }, [](T, T) { return T(1); });
}

// d|x|/dx = sign(x), taken as 0 at the kink.
template <typename T>
Var<T> abs(const Var<T>& x) {
  return detail::unary("abs", x, [](T v) { return std::abs(v); }, [](T v, T) { return detail::sign(v); });
}

template <typename T>
Var<T> square(const Var<T>& x) {
  return detail::unary("square", x, [](T v) { return v * v; }, [](T v, T) { return T(2) * v; });
}

template <typename T>
Var<T> exp(const Var<T>& x) {
  return detail::unary("exp", x, [](T v) { return std::exp(v); }, [](T, T y) { return y; });
}

// Defined for x > 0; x <= 0 gives -inf / NaN as std::log does.
template <typename T>
Var<T> log(const Var<T>& x) {
  return detail::unary("log", x, [](T v) { return std::log(v); }, [](T v, T) { return T(1) / v; });
}

template <typename T>
Var<T> tanh(const Var<T>& x) {
  auto dfdx = [](T, T y) { return T(1) - y * y; };
  if constexpr (std::is_same_v<T, float>) return detail::unary_from("tanh", x, detail::tanh_float, dfdx);
  else return detail::unary("tanh", x, [](T v) { return std::tanh(v); }, dfdx);
}

// Written so that exp never overflows: for v < 0 use e^v / (1 + e^v).
template <typename T>
Var<T> sigmoid(const Var<T>& x) {
  auto f = [](T v) {
    if (v >= 0) return T(1) / (T(1) + std::exp(-v));
    T e = std::exp(v);
    return e / (T(1) + e);
  };
  return detail::unary("sigmoid", x, f, [](T, T y) { return y * (T(1) - y); });
}

// y = x for x > 0, slope * x otherwise (slope 0 is ReLU).
template <typename T>
Var<T> leaky_relu(const Var<T>& x, typename Var<T>::scalar_type slope) {
  return detail::unary(
      "leaky_relu", x, [slope](T v) { return v > 0 ? v : slope * v; },
      [slope](T v, T) { return v > 0 ? T(1) : slope; });
}
// clang-format on

}  // namespace mg::ag
