#pragma once
// The plain reference the tests hold the Chebyshev kernels to: the polynomials T_k(L~) are
// materialised as DENSE double matrices (exactly what the real kernels avoid), and every product
// is an ordinary dense matrix product. Slow (O(V^2) memory) and only for small test graphs.
#include <cstdint>
#include <vector>

#include <Eigen/Dense>

#include "autograd/base/csr.hpp"

namespace mg::nn::reference {

template <typename T>
Eigen::MatrixXd dense(const Csr<T>& A) {
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(A.rows, A.cols);
  for (int64_t r = 0; r < A.rows; ++r)
    for (int64_t k = A.row_ptr[size_t(r)]; k < A.row_ptr[size_t(r + 1)]; ++k)
      D(r, A.col[size_t(k)]) += double(A.val[size_t(k)]);
  return D;
}

// T_0..T_(K-1) of L as dense V x V matrices.
template <typename T>
std::vector<Eigen::MatrixXd> chebyshev_polynomials(const Csr<T>& L, int64_t K) {
  Eigen::MatrixXd Ld = dense(L);
  std::vector<Eigen::MatrixXd> P;
  P.push_back(Eigen::MatrixXd::Identity(L.rows, L.rows));
  if (K > 1) P.push_back(Ld);
  for (int64_t k = 2; k < K; ++k) P.push_back(2.0 * Ld * P[size_t(k - 1)] - P[size_t(k - 2)]);
  return P;
}

// x: [B][V][F]. Returns Tcat [V][B][K][F] with slot k = T_k x.
template <typename T>
std::vector<double> forward(const Csr<T>& L, const std::vector<T>& x, int64_t B, int64_t K, int64_t F) {
  const int64_t V = L.rows;
  auto P = chebyshev_polynomials(L, K);
  std::vector<double> out(size_t(V * B * K * F));
  for (int64_t b = 0; b < B; ++b) {
    Eigen::MatrixXd xb(V, F);
    for (int64_t v = 0; v < V; ++v)
      for (int64_t f = 0; f < F; ++f) xb(v, f) = double(x[size_t((b * V + v) * F + f)]);
    for (int64_t k = 0; k < K; ++k) {
      Eigen::MatrixXd y = P[size_t(k)] * xb;
      for (int64_t v = 0; v < V; ++v)
        for (int64_t f = 0; f < F; ++f) out[size_t(((v * B + b) * K + k) * F + f)] = y(v, f);
    }
  }
  return out;
}

// g: dLoss/dT_k x as Tcat [V][B][K][F]. Returns dLoss/dx = sum_k T_k^T g_k as [B][V][F].
template <typename T>
std::vector<double> backward(const Csr<T>& L, const std::vector<T>& g, int64_t B, int64_t K, int64_t F) {
  const int64_t V = L.rows;
  auto P = chebyshev_polynomials(L, K);
  std::vector<double> dx(size_t(B * V * F), 0.0);
  for (int64_t b = 0; b < B; ++b)
    for (int64_t k = 0; k < K; ++k) {
      Eigen::MatrixXd gk(V, F);
      for (int64_t v = 0; v < V; ++v)
        for (int64_t f = 0; f < F; ++f) gk(v, f) = double(g[size_t(((v * B + b) * K + k) * F + f)]);
      Eigen::MatrixXd d = P[size_t(k)].transpose() * gk;
      for (int64_t v = 0; v < V; ++v)
        for (int64_t f = 0; f < F; ++f) dx[size_t((b * V + v) * F + f)] += d(v, f);
    }
  return dx;
}

// The whole ChebConv forward: y_b = sum_k T_k x_b Theta_k + bias, x [B][V][Fin], Theta [K*Fin][Fout]
// (row-major, block k = rows k*Fin..), bias [Fout] (per channel) or [V] (per vertex). Returns [B][V][Fout].
template <typename T>
std::vector<double> cheb_conv(const Csr<T>& L, const std::vector<T>& x, int64_t B, int64_t K, int64_t Fin,
                              const std::vector<T>& theta, int64_t Fout, const std::vector<T>& bias,
                              bool per_vertex_bias) {
  const int64_t V = L.rows;
  auto P = chebyshev_polynomials(L, K);
  std::vector<double> y(size_t(B * V * Fout), 0.0);
  for (int64_t b = 0; b < B; ++b) {
    Eigen::MatrixXd xb(V, Fin);
    for (int64_t v = 0; v < V; ++v)
      for (int64_t f = 0; f < Fin; ++f) xb(v, f) = double(x[size_t((b * V + v) * Fin + f)]);
    Eigen::MatrixXd yb = Eigen::MatrixXd::Zero(V, Fout);
    for (int64_t k = 0; k < K; ++k) {
      Eigen::MatrixXd th(Fin, Fout);
      for (int64_t i = 0; i < Fin; ++i)
        for (int64_t o = 0; o < Fout; ++o) th(i, o) = double(theta[size_t((k * Fin + i) * Fout + o)]);
      yb += P[size_t(k)] * xb * th;
    }
    for (int64_t v = 0; v < V; ++v)
      for (int64_t o = 0; o < Fout; ++o)
        y[size_t((b * V + v) * Fout + o)] = yb(v, o) + double(per_vertex_bias ? bias[size_t(v)] : bias[size_t(o)]);
  }
  return y;
}

}  // namespace mg::nn::reference
