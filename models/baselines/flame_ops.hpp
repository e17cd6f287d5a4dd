#pragma once
// The autograd ops that learn the FLAME-style model's skinning weights W (docs/baselines.md,
// "FLAME-style (trained here)"): linear blend skinning of many meshes, the edge smoothness prior on
// W and a row softmax (W's rows on the simplex), in double. Each is one forward and its backward,
// checked against central differences in tests/models/flame_test.cpp.
#include <array>
#include <vector>

#include "autograd/autograd.hpp"

namespace mg::baselines::flame {

// Y[n, v, :] = sum_k W[v, k] (G[n, k, :, 0:3] X[n, v, :] + G[n, k, :, 3]).
// W [V, K], X [N, V, 3], G [N, K, 3, 4] (one affine map per mesh and joint) -> Y [N, V, 3].
// Backward: gW[v, k] += sum_n <gY[n, v], A_nk(X[n, v])>; gX[n, v] += sum_k W[v, k] R_nk^T gY[n, v];
// gG[n, k] += sum_v W[v, k] gY[n, v] [X[n, v]; 1]^T. Each gradient element is summed in a fixed
// order by one iteration, so the result does not depend on the thread count.
ag::Var<double> lbs(const ag::Var<double>& W, const ag::Var<double>& X, const ag::Var<double>& G);

// sum over edges (u, v) of |W[u, :] - W[v, :]|^2, a scalar (W [V, K]).  Backward: gW[u] += 2 g (W_u - W_v),
// gW[v] -= 2 g (W_u - W_v).
ag::Var<double> edge_smoothness(const ag::Var<double>& W, const std::vector<std::array<int, 2>>& edges);

// Row softmax of logits [V, K], composed of the engine's ops: exp(L - log(exp(L) 1) 1^T).
ag::Var<double> softmax_rows(const ag::Var<double>& logits);

}  // namespace mg::baselines::flame
