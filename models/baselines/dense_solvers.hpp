#pragma once
// The dense decompositions the baselines share, compiled in one file: Eigen's symmetric
// eigensolver and its complete orthogonal decomposition each cost several seconds of compile time
// in every file that instantiates them (bench/README.md, "Build time"); and the principal
// directions built on the eigensolver, so that the linear composite and the PCA model compute
// them one way.
//
// Shapes (double): G is n by n symmetric; A is m by n, b has m rows; Y is D by N.
#include <Eigen/Core>
#include <memory>

namespace mg::baselines {

// Eigenvalues of a symmetric G, largest first, and the eigenvectors as columns in the same order.
struct SymmetricEigen {
  Eigen::VectorXd values;   // n, descending
  Eigen::MatrixXd vectors;  // n by n, orthonormal columns, each with the solver's own sign
};
// Throws mg::Error naming `what` when the solver does not converge.
SymmetricEigen descending_eigen(const Eigen::MatrixXd& G, const char* what);

// Leading k principal directions of the columns of Y (not centred here) through the N by N Gram
// matrix: Y^T Y = W S^2 W^T gives U = Y W S^-1, D by k with orthonormal columns, each signed so
// that its largest-magnitude entry is positive (reproducible). sigma: the k leading singular values
// of Y, descending. Directions with a zero singular value (k above Y's rank) are completed to an
// orthonormal set from unit vectors; k <= min(D, N). Cost O(D N^2 + N^3). Throws mg::Error naming `what`.
Eigen::MatrixXd principal_directions(const Eigen::MatrixXd& Y, int k, Eigen::VectorXd& sigma, const char* what);

// Minimum-norm least-squares solutions of A x = b for a fixed A, rank-revealing (a rank-deficient A,
// such as a zero core slice or two subspaces that share a direction, is harmless).
class LeastSquares {
 public:
  LeastSquares();
  explicit LeastSquares(const Eigen::MatrixXd& A);
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const;  // x, n rows
  Eigen::Index rows() const;                              // m (0 before an A is given)

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;  // shared: a fitted model copies cheaply and never changes it
};

}  // namespace mg::baselines
