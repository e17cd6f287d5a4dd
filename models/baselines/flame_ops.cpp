#include "models/baselines/flame_ops.hpp"

namespace mg::baselines::flame {

ag::Var<double> lbs(const ag::Var<double>& W, const ag::Var<double>& X, const ag::Var<double>& G) {
  const ag::Shape &sw = W.shape(), &sx = X.shape(), &sg = G.shape();
  if (sw.size() != 2 || sx.size() != 3 || sg.size() != 4 || sx[1] != sw[0] || sx[2] != 3 || sg[0] != sx[0] ||
      sg[1] != sw[1] || sg[2] != 3 || sg[3] != 4)
    throw Error(msg("flame lbs: shapes W ", ag::shape_str(sw), ", X ", ag::shape_str(sx), ", G ", ag::shape_str(sg),
                    " do not match (W [V, K], X [N, V, 3], G [N, K, 3, 4])"));
  const int64_t N = sx[0], V = sw[0], K = sw[1];
  auto y = ag::Tensor<double>::uninit({N, V, 3});
  const double *w = W.value().data(), *x = X.value().data(), *g = G.value().data();
  double* yp = y.data();
#pragma omp parallel for schedule(static) if (N * V > 32768)
  for (int64_t nv = 0; nv < N * V; ++nv) {
    const int64_t n = nv / V, v = nv % V;
    const double* xv = x + 3 * nv;
    double out[3] = {0, 0, 0};
    for (int64_t k = 0; k < K; ++k) {
      const double* A = g + (n * K + k) * 12;
      for (int r = 0; r < 3; ++r)
        out[r] += w[v * K + k] * (A[4 * r] * xv[0] + A[4 * r + 1] * xv[1] + A[4 * r + 2] * xv[2] + A[4 * r + 3]);
    }
    for (int r = 0; r < 3; ++r) yp[3 * nv + r] = out[r];
  }
  return ag::record<double>(
      "flame_lbs", std::move(y), {W, X, G},
      [W, X, G, N, V, K](const ag::Tensor<double>& gy, const std::vector<ag::Tensor<double>*>& gi) {
        const double *w = W.value().data(), *x = X.value().data(), *g = G.value().data(), *gyp = gy.data();
        if (gi[0]) {
          double* gw = gi[0]->data();
#pragma omp parallel for schedule(static) if (N * V > 32768)
          for (int64_t v = 0; v < V; ++v)
            for (int64_t k = 0; k < K; ++k) {
              double s = 0;
              for (int64_t n = 0; n < N; ++n) {
                const double *A = g + (n * K + k) * 12, *xv = x + 3 * (n * V + v), *gv = gyp + 3 * (n * V + v);
                for (int r = 0; r < 3; ++r)
                  s += gv[r] * (A[4 * r] * xv[0] + A[4 * r + 1] * xv[1] + A[4 * r + 2] * xv[2] + A[4 * r + 3]);
              }
              gw[v * K + k] += s;
            }
        }
        if (gi[1]) {
          double* gx = gi[1]->data();
#pragma omp parallel for schedule(static) if (N * V > 32768)
          for (int64_t nv = 0; nv < N * V; ++nv) {
            const int64_t n = nv / V, v = nv % V;
            const double* gv = gyp + 3 * nv;
            for (int64_t k = 0; k < K; ++k) {
              const double* A = g + (n * K + k) * 12;
              for (int c = 0; c < 3; ++c)
                gx[3 * nv + c] += w[v * K + k] * (A[c] * gv[0] + A[4 + c] * gv[1] + A[8 + c] * gv[2]);
            }
          }
        }
        if (gi[2]) {
          double* gg = gi[2]->data();
#pragma omp parallel for schedule(static) if (N * V > 32768)
          for (int64_t nk = 0; nk < N * K; ++nk) {
            const int64_t n = nk / K, k = nk % K;
            double s[12] = {0};
            for (int64_t v = 0; v < V; ++v) {
              const double *xv = x + 3 * (n * V + v), *gv = gyp + 3 * (n * V + v), wk = w[v * K + k];
              for (int r = 0; r < 3; ++r) {
                s[4 * r] += wk * gv[r] * xv[0];
                s[4 * r + 1] += wk * gv[r] * xv[1];
                s[4 * r + 2] += wk * gv[r] * xv[2];
                s[4 * r + 3] += wk * gv[r];
              }
            }
            for (int e = 0; e < 12; ++e) gg[nk * 12 + e] += s[e];
          }
        }
      });
}

ag::Var<double> edge_smoothness(const ag::Var<double>& W, const std::vector<std::array<int, 2>>& edges) {
  const ag::Shape& sw = W.shape();
  if (sw.size() != 2) throw Error(msg("flame edge_smoothness: W has shape ", ag::shape_str(sw), ", expected [V, K]"));
  const int64_t V = sw[0], K = sw[1];
  for (const auto& e : edges)
    if (e[0] < 0 || e[1] < 0 || e[0] >= V || e[1] >= V)
      throw Error(msg("flame edge_smoothness: edge (", e[0], ", ", e[1], ") outside the ", V, " vertices"));
  const double* w = W.value().data();
  double s = 0;
  for (const auto& e : edges)
    for (int64_t k = 0; k < K; ++k) {
      const double d = w[e[0] * K + k] - w[e[1] * K + k];
      s += d * d;
    }
  return ag::record<double>("flame_edge_smoothness", ag::Tensor<double>(ag::Shape{}, s), {W},
                            [W, edges, K](const ag::Tensor<double>& gy, const std::vector<ag::Tensor<double>*>& gi) {
                              if (!gi[0]) return;
                              const double* w = W.value().data();
                              double* gw = gi[0]->data();
                              const double g2 = 2 * gy[0];
                              for (const auto& e : edges)
                                for (int64_t k = 0; k < K; ++k) {
                                  const double d = g2 * (w[e[0] * K + k] - w[e[1] * K + k]);
                                  gw[e[0] * K + k] += d;
                                  gw[e[1] * K + k] -= d;
                                }
                            });
}

ag::Var<double> softmax_rows(const ag::Var<double>& logits) {
  const ag::Shape& s = logits.shape();
  if (s.size() != 2) throw Error(msg("flame softmax_rows: shape ", ag::shape_str(s), ", expected [V, K]"));
  const auto ones_col = ag::constant(ag::Tensor<double>({s[1], 1}, 1.0));
  const auto ones_row = ag::constant(ag::Tensor<double>({1, s[1]}, 1.0));
  const auto lse = ag::log(ag::matmul(ag::exp(logits), ones_col));  // [V, 1]
  return ag::exp(ag::sub(logits, ag::matmul(lse, ones_row)));
}

}  // namespace mg::baselines::flame
