#pragma once
// Matrix products (ag::gemm on maps of the tensors' storage) and the broadcast bias add.
#include "autograd/gemm.hpp"
#include "autograd/ops_elementwise.hpp"

namespace mg::ag {

namespace detail {
template <typename T>
using CMap = Eigen::Map<const RowMatrix<T>>;
template <typename T>
using MMap = Eigen::Map<RowMatrix<T>>;

}  // namespace detail

// [M,K] x [K,N] -> [M,N].  Backward: gA += gC B^T, gB += A^T gC.
template <typename T>
Var<T> matmul(const Var<T>& a, const Var<T>& b) {
  detail::check_defined("matmul", a);
  detail::check_defined("matmul", b);
  const Shape &sa = a.shape(), &sb = b.shape();
  if (sa.size() != 2 || sb.size() != 2 || sa[1] != sb[0])
    throw Error(msg("matmul: shapes ", shape_str(sa), " and ", shape_str(sb), " do not chain ([M,K] x [K,N])"));
  const int64_t M = sa[0], N = sb[1];
  Tensor<T> c({M, N});
  gemm(c.mat(), a.value().mat(), b.value().mat(), false);
  return make_result("matmul", std::move(c), {a, b}, [](Node<T>& n) {
    auto g = n.grad.mat();
    if (Tensor<T>* ga = n.grad_in(0)) gemm(ga->mat(), g, n.in(1).mat().transpose(), true);
    if (Tensor<T>* gb = n.grad_in(1)) gemm(gb->mat(), n.in(0).mat().transpose(), g, true);
  });
}

// [B,M,K] x [B,K,N] -> [B,M,N], one GEMM per batch item; or [B,M,K] x [K,N] (one shared right
// operand), which is a single [B*M,K] x [K,N] GEMM.
template <typename T>
Var<T> bmm(const Var<T>& a, const Var<T>& b) {
  detail::check_defined("bmm", a);
  detail::check_defined("bmm", b);
  const Shape &sa = a.shape(), &sb = b.shape();
  const bool shared = sb.size() == 2;
  if (sa.size() != 3 || (sb.size() != 3 && !shared) || (!shared && sb[0] != sa[0]) || sb[sb.size() - 2] != sa[2])
    throw Error(msg("bmm: shapes ", shape_str(sa), " and ", shape_str(sb),
                    " do not chain ([B,M,K] x [B,K,N] or [B,M,K] x [K,N])"));
  const int64_t B = sa[0], M = sa[1], K = sa[2], N = sb.back();
  Tensor<T> c({B, M, N});
  const T *ap = a.value().data(), *bp = b.value().data();
  if (shared) {
    gemm(c.mat(B * M, N), detail::CMap<T>(ap, B * M, K), detail::CMap<T>(bp, K, N), false);
  } else {
    for (int64_t i = 0; i < B; ++i)
      gemm(detail::MMap<T>(c.data() + i * M * N, M, N), detail::CMap<T>(ap + i * M * K, M, K),
           detail::CMap<T>(bp + i * K * N, K, N), false);
  }
  return make_result("bmm", std::move(c), {a, b}, [=](Node<T>& n) {
    const T *ap = n.in(0).data(), *bp = n.in(1).data(), *g = n.grad.data();
    Tensor<T>*ga = n.grad_in(0), *gb = n.grad_in(1);
    if (shared) {
      detail::CMap<T> G(g, B * M, N);
      if (ga) gemm(ga->mat(B * M, K), G, detail::CMap<T>(bp, K, N).transpose(), true);
      if (gb) gemm(gb->mat(K, N), detail::CMap<T>(ap, B * M, K).transpose(), G, true);
      return;
    }
    for (int64_t i = 0; i < B; ++i) {
      detail::CMap<T> G(g + i * M * N, M, N);
      if (ga)
        gemm(detail::MMap<T>(ga->data() + i * M * K, M, K), G, detail::CMap<T>(bp + i * K * N, K, N).transpose(), true);
      if (gb)
        gemm(detail::MMap<T>(gb->data() + i * K * N, K, N), detail::CMap<T>(ap + i * M * K, M, K).transpose(), G, true);
    }
  });
}

// x [..., C] + b [C] broadcast over every leading index.  Backward: gx += gy, gb += column sums of gy.
template <typename T>
Var<T> add_bias(const Var<T>& x, const Var<T>& b) {
  detail::check_defined("add_bias", x);
  detail::check_defined("add_bias", b);
  const Shape &sx = x.shape(), &sb = b.shape();
  if (sx.empty() || sb.size() != 1 || sb[0] != sx.back())
    throw Error(msg("add_bias: shapes ", shape_str(sx), " and ", shape_str(sb), " do not match (x [..., C], b [C])"));
  Tensor<T> y = x.value();
  if (y.is_view()) y = y.clone();
  y.mat().rowwise() += b.value().mat(1, sb[0]).row(0);
  return make_result("add_bias", std::move(y), {x, b}, [](Node<T>& n) {
    auto g = n.grad.mat();
    if (Tensor<T>* gx = n.grad_in(0)) gx->mat() += g;
    if (Tensor<T>* gb = n.grad_in(1)) gb->mat(1, gb->numel()) += g.colwise().sum();
  });
}

// Instantiated once for float and double, in autograd/ops_linalg.cpp, not in every file that
// multiplies: each product pulls in gemm's and Eigen's GEMM templates.
extern template Var<float> matmul<float>(const Var<float>&, const Var<float>&);
extern template Var<float> bmm<float>(const Var<float>&, const Var<float>&);
extern template Var<float> add_bias<float>(const Var<float>&, const Var<float>&);
extern template Var<double> matmul<double>(const Var<double>&, const Var<double>&);
extern template Var<double> bmm<double>(const Var<double>&, const Var<double>&);
extern template Var<double> add_bias<double>(const Var<double>&, const Var<double>&);

}  // namespace mg::ag
