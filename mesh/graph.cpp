#include "mesh/graph.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <tuple>

namespace mg::mesh {

Csr<double> adjacency(int n, const Faces& F) {
  std::vector<std::pair<int, int>> e;
  e.reserve(size_t(F.rows()) * 6);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      int a = F(f, k), b = F(f, (k + 1) % 3);
      if (a < 0 || b < 0 || a >= n || b >= n)
        throw Error(msg("adjacency: face ", f, " refers to vertex out of [0, ", n, ")"));
      if (a == b) continue;
      e.push_back({a, b});
      e.push_back({b, a});
    }
  // An edge of two faces is listed twice; A is 0/1, so each pair is kept once rather than summed.
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  std::vector<Csr<double>::Entry> entries;
  entries.reserve(e.size());
  for (auto& p : e) entries.push_back({p.first, p.second, 1.0});
  return Csr<double>::from_entries(n, n, std::move(entries), "adjacency");
}

Csr<double> normalized_laplacian(const Csr<double>& A) {
  const int64_t n = A.rows;
  std::vector<double> dinv(size_t(n), 0.0);  // D^-1/2, 0 for an isolated vertex
  for (int64_t i = 0; i < n; ++i) {
    double d = 0;
    for (int64_t k = A.row_ptr[i]; k < A.row_ptr[i + 1]; ++k) d += A.val[k];
    dinv[size_t(i)] = d > 0 ? 1 / std::sqrt(d) : 0;
  }
  std::vector<Csr<double>::Entry> entries;
  entries.reserve(size_t(A.nnz() + n));
  for (int64_t i = 0; i < n; ++i) {
    entries.push_back({i, int32_t(i), dinv[size_t(i)] > 0 ? 1.0 : 0.0});
    for (int64_t k = A.row_ptr[i]; k < A.row_ptr[i + 1]; ++k) {
      int j = A.col[k];
      if (j == i) continue;  // a self-loop in A would only shift the diagonal; meshes have none
      entries.push_back({i, j, -dinv[size_t(i)] * A.val[k] * dinv[size_t(j)]});
    }
  }
  return Csr<double>::from_entries(n, n, std::move(entries), "normalized_laplacian");
}

namespace {

void spmv(const Csr<double>& A, const double* x, double* y) {
  for (int64_t i = 0; i < A.rows; ++i) {
    double s = 0;
    for (int64_t k = A.row_ptr[i]; k < A.row_ptr[i + 1]; ++k) s += A.val[k] * x[A.col[k]];
    y[i] = s;
  }
}

}  // namespace

double lambda_max(const Csr<double>& L, double tol, int max_iter) {
  const Eigen::Index n = L.rows;
  if (n == 0) throw Error("lambda_max: empty matrix");
  const int m_max = int(std::min<Eigen::Index>(max_iter, n));
  Eigen::MatrixXd Q(n, m_max + 1);
  // A fixed, non-symmetric start vector (deterministic, and not orthogonal to any eigenvector in practice).
  uint64_t s = 0x9E3779B97F4A7C15ull;
  for (Eigen::Index i = 0; i < n; ++i) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    Q(i, 0) = double(s >> 11) / double(1ull << 53) + 0.5;
  }
  Q.col(0).normalize();
  std::vector<double> alpha, beta;
  Eigen::VectorXd w(n);
  double theta = 0;
  for (int k = 0; k < m_max; ++k) {
    spmv(L, Q.col(k).data(), w.data());
    alpha.push_back(Q.col(k).dot(w));
    // Full reorthogonalisation (twice) keeps the Krylov basis orthogonal, so no ghost eigenvalues.
    for (int pass = 0; pass < 2; ++pass) w -= Q.leftCols(k + 1) * (Q.leftCols(k + 1).transpose() * w);
    double b = w.norm();
    Eigen::VectorXd d = Eigen::Map<Eigen::VectorXd>(alpha.data(), k + 1);
    Eigen::VectorXd e = Eigen::Map<Eigen::VectorXd>(beta.data(), k);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es;
    es.computeFromTridiagonal(d, e, Eigen::ComputeEigenvectors);
    theta = es.eigenvalues()(k);
    double residual = std::abs(b * es.eigenvectors()(k, k));  // |beta_k * last component of the Ritz vector|
    if (residual <= tol * std::max(std::abs(theta), 1e-300) || b <= 1e-14 * std::max(std::abs(theta), 1.0))
      return theta;
    beta.push_back(b);
    Q.col(k + 1) = w / b;
  }
  throw Error(msg("lambda_max: Lanczos did not converge to tolerance ", tol, " in ", m_max, " steps (last estimate ",
                  theta, ")"));
}

Csr<double> scaled_laplacian(const Csr<double>& L, double lmax) {
  if (!(lmax > 0)) throw Error(msg("scaled_laplacian: lambda_max must be positive, got ", lmax));
  Csr<double> S = L;
  for (int64_t i = 0; i < S.rows; ++i)
    for (int64_t k = S.row_ptr[i]; k < S.row_ptr[i + 1]; ++k) S.val[k] = 2 * S.val[k] / lmax - (S.col[k] == i ? 1 : 0);
  return S;
}

namespace {

// BFS levels from s over unvisited vertices; returns the vertices of the last level.
std::vector<int> last_level(const Csr<double>& A, int s, const std::vector<char>& done, int* depth) {
  std::vector<int> level(size_t(A.rows), -1), cur = {s}, last;
  level[size_t(s)] = 0;
  *depth = 0;
  while (!cur.empty()) {
    last = cur;
    std::vector<int> next;
    for (int v : cur)
      for (int64_t k = A.row_ptr[v]; k < A.row_ptr[v + 1]; ++k) {
        int u = A.col[k];
        if (!done[size_t(u)] && level[size_t(u)] < 0) {
          level[size_t(u)] = level[size_t(v)] + 1;
          next.push_back(u);
        }
      }
    if (!next.empty()) ++*depth;
    cur = std::move(next);
  }
  return last;
}

}  // namespace

std::vector<int> reverse_cuthill_mckee(const Csr<double>& A) {
  const int n = int(A.rows);
  auto deg = [&](int v) { return A.row_ptr[v + 1] - A.row_ptr[v]; };
  std::vector<char> done(size_t(n), 0);
  std::vector<int> order;
  order.reserve(size_t(n));
  for (int seed = 0; seed < n; ++seed) {
    if (done[size_t(seed)]) continue;
    // George-Liu pseudo-peripheral start: move to a min-degree vertex of the last BFS level while the depth grows.
    int s = seed, depth = 0;
    auto last = last_level(A, s, done, &depth);
    for (int it = 0; it < 8; ++it) {
      int c = *std::min_element(last.begin(), last.end(),
                                [&](int a, int b) { return std::make_pair(deg(a), a) < std::make_pair(deg(b), b); });
      int d2 = 0;
      auto l2 = last_level(A, c, done, &d2);
      if (d2 <= depth) break;
      s = c, depth = d2, last = std::move(l2);
    }
    size_t head = order.size();
    order.push_back(s);
    done[size_t(s)] = 1;
    while (head < order.size()) {
      int v = order[head++];
      std::vector<int> nb;
      for (int64_t k = A.row_ptr[v]; k < A.row_ptr[v + 1]; ++k)
        if (!done[size_t(A.col[k])]) nb.push_back(A.col[k]);
      std::sort(nb.begin(), nb.end(),
                [&](int a, int b) { return std::make_pair(deg(a), a) < std::make_pair(deg(b), b); });
      for (int u : nb) {
        done[size_t(u)] = 1;
        order.push_back(u);
      }
    }
  }
  std::reverse(order.begin(), order.end());
  return order;
}

std::vector<int> inverse_permutation(const std::vector<int>& perm) {
  std::vector<int> inv(perm.size(), -1);
  for (size_t k = 0; k < perm.size(); ++k) {
    if (perm[k] < 0 || size_t(perm[k]) >= perm.size() || inv[size_t(perm[k])] >= 0)
      throw Error(msg("permutation: entry ", k, " = ", perm[k], " is out of range or repeated"));
    inv[size_t(perm[k])] = int(k);
  }
  return inv;
}

Csr<double> permute_symmetric(const Csr<double>& A, const std::vector<int>& perm) {
  auto inv = inverse_permutation(perm);
  if (int64_t(perm.size()) != A.rows) throw Error("permute_symmetric: permutation size differs from the matrix");
  std::vector<Csr<double>::Entry> entries = A.entries();
  for (auto& e : entries) e = {inv[size_t(e.row)], inv[size_t(e.col)], e.val};
  return Csr<double>::from_entries(A.rows, A.cols, std::move(entries), "permute_symmetric");
}

namespace {

// P with (P X).row(i) = X.row(perm[i]); checks that perm is a permutation of the n rows. Eigen's P
// moves row i to row indices[i], so its indices are the inverse permutation.
Eigen::PermutationMatrix<Eigen::Dynamic> row_gather(const std::vector<int>& perm, Eigen::Index n, const char* what) {
  const std::vector<int> inv = inverse_permutation(perm);  // validates
  if (Eigen::Index(perm.size()) != n) throw Error(msg(what, ": permutation size differs from the rows"));
  return Eigen::PermutationMatrix<Eigen::Dynamic>(Eigen::Map<const Eigen::VectorXi>(inv.data(), n));
}

}  // namespace

Features permute_rows(const Features& X, const std::vector<int>& perm) {
  return row_gather(perm, X.rows(), "permute_rows") * X;
}

Mesh permute_vertices(const Mesh& m, const std::vector<int>& perm) {
  const auto P = row_gather(perm, m.V.rows(), "permute_vertices");
  const Eigen::VectorXi& inv = P.indices();  // old vertex -> new
  Mesh out;
  out.V = P * m.V;
  if (m.C.rows()) out.C = P * m.C;
  out.F = m.F.unaryExpr([&inv](int v) { return inv[v]; });
  return out;
}

}  // namespace mg::mesh
