#pragma once
// The sparse Chebyshev kernels alone, as bench_layers and bench_roofline time them: both
// evaluation orders (layers/cheb_conv_nodes.hpp) of one K = 3 layer's forward + backward on
// preallocated buffers, and the bytes each must move at least (every slot pass once, neighbour
// gathers counted once, + the CSR arrays once per sparse product):
//   expand first: cheb_forward + cheb_backward on Tcat [V][B][K][F]: 13 slot passes, 4 products;
//   theta first:  cheb_clenshaw on [B][V][K][F] + cheb_transposed_interleaved into [B][V][K][F]:
//                 14 slot passes (12 + the copy of dY into slot 0), 4 products.
#include <cstdint>

#include "autograd/autograd.hpp"
#include "bench_util.hpp"
#include "layers/cheb_kernels.hpp"

namespace mg::bench {

struct SparseTiming {
  double seconds = 0, bytes = 0;
  double gbs() const { return bytes / seconds / 1e9; }
};

inline SparseTiming time_sparse(const nn::ChebGraph<float>& g, int64_t B, int64_t F, bool theta_first, int reps) {
  const int64_t V = g.vertices(), K = 3, nnz = g.op->nnz();
  const double slot = double(V * B * F) * sizeof(float);
  const double csr = double(nnz) * (sizeof(int32_t) + sizeof(float)) + double(V + 1) * sizeof(int64_t);
  // Tensors, as the layer uses: large ones come from the block cache (huge pages).
  ag::Tensor<float> a({V, B, K * F}, 0.5f), b({V, B, K * F}, 0.25f), g0({B, V, F}, 0.1f);
  SparseTiming t;
  if (theta_first) {
    t.seconds = median(time_runs(1, reps, [&] {
      nn::cheb_clenshaw(g, a.data(), B, K, F);
      nn::cheb_transposed_interleaved(g, g0.data(), b.data(), B, K, F);
    }));
    t.bytes = 14.0 * slot + 4.0 * csr;
  } else {
    t.seconds = median(time_runs(1, reps, [&] {
      nn::cheb_forward(g, a.data(), B, K, F);
      nn::cheb_backward(g, b.data(), B, K, F);
    }));
    t.bytes = 13.0 * slot + 4.0 * csr;
  }
  return t;
}

}  // namespace mg::bench
