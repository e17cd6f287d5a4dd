// Graph operators (mesh/graph.hpp) and cotangent weights (mesh/cotangent_weights.hpp).
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "mesh/cotangent_weights.hpp"
#include "mesh/graph.hpp"

using namespace mg::mesh;

namespace {

// nx by ny vertices; each cell split along its (x, y)-(x+1, y+1) diagonal. `equilateral` shifts odd rows
// by half a cell, scales y by sqrt(3)/2 and alternates the diagonals: the equilateral lattice.
Mesh grid(int nx, int ny, double h, bool equilateral) {
  Mesh m;
  m.V.resize(nx * ny, 3);
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x)
      m.V.row(y * nx + x) << h * (x + (equilateral && (y % 2) ? 0.5 : 0.0)),
          h * y * (equilateral ? std::sqrt(0.75) : 1), 0;
  std::vector<Eigen::RowVector3i> f;
  for (int y = 0; y + 1 < ny; ++y)
    for (int x = 0; x + 1 < nx; ++x) {
      int a = y * nx + x, b = a + 1, c = a + nx, d = c + 1;
      if (!equilateral || y % 2 == 0) {
        f.push_back({a, b, equilateral ? c : d});
        f.push_back(equilateral ? Eigen::RowVector3i(b, d, c) : Eigen::RowVector3i(a, d, c));
      } else {
        f.push_back({a, b, d});
        f.push_back({a, d, c});
      }
    }
  m.F.resize(Eigen::Index(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.F.row(Eigen::Index(i)) = f[i];
  return m;
}

Eigen::MatrixXd dense(const mg::Csr<double>& A) {
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(A.rows, A.cols);
  for (int64_t i = 0; i < A.rows; ++i)
    for (int64_t k = A.row_ptr[i]; k < A.row_ptr[i + 1]; ++k) D(i, A.col[k]) = A.val[k];
  return D;
}

}  // namespace

TEST_CASE("cotangent: right-isoceles grid weights match the closed form (1 axis edges, 0 diagonals, 1/2 boundary)") {
  const int nx = 5, ny = 4;
  Mesh m = grid(nx, ny, 0.37, false);
  Eigen::MatrixXd W = Eigen::MatrixXd(cotangent_weights(m.V, m.F));
  CHECK((W - W.transpose()).cwiseAbs().maxCoeff() == 0.0);
  int checked = 0;
  for (int i = 0; i < nx * ny; ++i)
    for (int j = 0; j < nx * ny; ++j) {
      int dx = std::abs(j % nx - i % nx), dy = std::abs(j / nx - i / nx);
      double expect = 0;
      if (dx + dy == 1) {
        bool boundary_edge =
            (dy == 0 && (i / nx == 0 || i / nx == ny - 1)) || (dx == 0 && (i % nx == 0 || i % nx == nx - 1));
        expect = boundary_edge ? 0.5 : 1.0;
        ++checked;
      }
      CHECK_MESSAGE(std::abs(W(i, j) - expect) < 1e-12, "edge ", i, "-", j);
    }
  CHECK(checked == 2 * ((nx - 1) * ny + nx * (ny - 1)));
}

TEST_CASE("cotangent: equilateral lattice weights are 1/sqrt(3) inside and 1/(2 sqrt(3)) on the boundary") {
  const int nx = 6, ny = 5;
  Mesh m = grid(nx, ny, 2.0, true);
  Eigen::SparseMatrix<double> W = cotangent_weights(m.V, m.F);
  int edges = 0;
  for (int c = 0; c < W.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(W, c); it; ++it) {
      int i = int(it.row()), j = int(it.col());
      // An edge in two faces is interior; the boundary (including the zig-zag sides) has one.
      int faces = 0;
      for (Eigen::Index f = 0; f < m.F.rows(); ++f)
        faces += (m.F.row(f).array() == i).any() && (m.F.row(f).array() == j).any();
      double expect = faces == 2 ? 1 / std::sqrt(3.0) : 0.5 / std::sqrt(3.0);
      CHECK(std::abs(it.value() - expect) < 1e-12);
      ++edges;
    }
  CHECK(edges > 0);
  Eigen::SparseMatrix<double> L = cotangent_laplacian(m.V, m.F);
  CHECK((L * Eigen::VectorXd::Ones(L.rows())).cwiseAbs().maxCoeff() < 1e-12);  // constants in the null space
}

TEST_CASE("cotangent: a negative weight (obtuse opposite angles) is clamped to zero") {
  // Rhombus with 120-degree angles opposite the shared edge: cot = -1/sqrt(3) on both sides.
  Vertices V(4, 3);
  V << 0, 0, 0, 2, 0, 0, 1, 1 / std::sqrt(3.0), 0, 1, -1 / std::sqrt(3.0), 0;
  Faces F(2, 3);
  F << 0, 1, 2, 1, 0, 3;
  Eigen::MatrixXd W = Eigen::MatrixXd(cotangent_weights(V, F));
  CHECK(W(0, 1) == 0.0);
  CHECK(std::abs(W(0, 2) - 0.5 * std::sqrt(3.0)) < 1e-12);  // boundary edge: 1/2 cot(30 degrees)
}

TEST_CASE("graph: normalised Laplacian, lambda_max against a dense eigen-solve, scaled Laplacian in [-1, 1]") {
  Mesh m = grid(7, 5, 1.0, false);
  const int n = int(m.V.rows());
  auto A = adjacency(n, m.F);
  A.validate("adjacency");
  CHECK(A.nnz() == 2 * ((6 * 5) + (7 * 4) + (6 * 4)));
  auto L = normalized_laplacian(A);
  L.validate("laplacian");
  Eigen::MatrixXd Ad = dense(A), Ld = dense(L);
  Eigen::VectorXd dinv = Ad.rowwise().sum().cwiseSqrt().cwiseInverse();
  Eigen::MatrixXd expect = Eigen::MatrixXd::Identity(n, n) - dinv.asDiagonal() * Ad * dinv.asDiagonal();
  CHECK((Ld - expect).cwiseAbs().maxCoeff() < 1e-15);
  for (int64_t i = 0; i < L.rows; ++i) {  // diagonal stored explicitly
    bool has = false;
    for (int64_t k = L.row_ptr[i]; k < L.row_ptr[i + 1]; ++k) has |= L.col[k] == i;
    CHECK(has);
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Ld);
  double exact = es.eigenvalues().maxCoeff(), lm = lambda_max(L, 1e-12);
  MESSAGE("lambda_max Lanczos " << lm << " dense " << exact);
  CHECK(std::abs(lm - exact) < 1e-9);
  auto S = scaled_laplacian(L, lm);
  S.validate("scaled");
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es2(dense(S));
  CHECK(std::abs(es2.eigenvalues().maxCoeff() - 1) < 1e-9);
  CHECK(es2.eigenvalues().minCoeff() >= -1 - 1e-12);
}

TEST_CASE("graph: reverse Cuthill-McKee is a permutation that shrinks the bandwidth and permutes consistently") {
  Mesh m = grid(12, 9, 1.0, false);
  const int n = int(m.V.rows());
  std::vector<int> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(3));
  Mesh s = permute_vertices(m, order);
  auto A = adjacency(n, s.F);
  auto bandwidth = [](const mg::Csr<double>& M) {
    int64_t b = 0;
    for (int64_t i = 0; i < M.rows; ++i)
      for (int64_t k = M.row_ptr[i]; k < M.row_ptr[i + 1]; ++k) b = std::max<int64_t>(b, std::abs(M.col[k] - i));
    return b;
  };
  auto perm = reverse_cuthill_mckee(A);
  auto sorted = perm;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < n; ++i) CHECK(sorted[size_t(i)] == i);
  auto P = permute_symmetric(A, perm);
  P.validate("permuted");
  MESSAGE("bandwidth shuffled " << bandwidth(A) << " -> RCM " << bandwidth(P));
  CHECK(bandwidth(P) <= 14);
  CHECK(bandwidth(A) > 2 * bandwidth(P));
  // Permuting the matrix equals building it from the permuted mesh.
  Mesh r = permute_vertices(s, perm);
  auto B = adjacency(n, r.F);
  CHECK(B.col == P.col);
  CHECK(B.row_ptr == P.row_ptr);
  Features X = s.V;
  CHECK((permute_rows(X, perm).array() == Features(r.V).array()).all());
}
