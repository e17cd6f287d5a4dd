#pragma once
// The two dense decompositions both baselines use, compiled in one file: Eigen's symmetric
// eigensolver and its complete orthogonal decomposition each cost several seconds of compile time
// in every file that instantiates them (bench/README.md, "Build time").
//
// Shapes (double): G is n by n symmetric; A is m by n, b has m rows.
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
