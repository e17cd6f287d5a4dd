#include "models/baselines/dense_solvers.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "autograd/base/error.hpp"

namespace mg::baselines {

SymmetricEigen descending_eigen(const Eigen::MatrixXd& G, const char* what) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G);
  if (es.info() != Eigen::Success) throw Error(msg(what, ": eigendecomposition of a Gram matrix failed"));
  // Eigen returns ascending order; reversing copies the values and columns exactly.
  return {es.eigenvalues().reverse(), es.eigenvectors().rowwise().reverse()};
}

struct LeastSquares::Impl {
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
};

LeastSquares::LeastSquares() = default;

LeastSquares::LeastSquares(const Eigen::MatrixXd& A) {
  auto impl = std::make_shared<Impl>();
  impl->cod.compute(A);
  impl_ = std::move(impl);
}

Eigen::VectorXd LeastSquares::solve(const Eigen::VectorXd& b) const {
  if (!impl_) throw Error("LeastSquares::solve: no matrix was decomposed");
  if (b.size() != impl_->cod.rows())
    throw Error(msg("LeastSquares::solve: right-hand side of length ", b.size(), ", expected ", impl_->cod.rows()));
  return impl_->cod.solve(b);
}

Eigen::Index LeastSquares::rows() const { return impl_ ? impl_->cod.rows() : 0; }

}  // namespace mg::baselines
