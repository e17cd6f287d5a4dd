#include "models/baselines/dense_solvers.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"

namespace mg::baselines {

SymmetricEigen descending_eigen(const Eigen::MatrixXd& G, const char* what) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G);
  if (es.info() != Eigen::Success) throw Error(msg(what, ": eigendecomposition of a Gram matrix failed"));
  // Eigen returns ascending order; reversing copies the values and columns exactly.
  return {es.eigenvalues().reverse(), es.eigenvectors().rowwise().reverse()};
}

Eigen::MatrixXd principal_directions(const Eigen::MatrixXd& Y, int k, Eigen::VectorXd& sigma, const char* what) {
  const SymmetricEigen es = descending_eigen(Y.transpose() * Y, what);
  const double top = std::max(es.values(0), 0.0);
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(Y.rows(), k);
  sigma.resize(k);
  int filled = 0;
  for (int c = 0; c < k; ++c) {
    double lambda = es.values(c);
    sigma(c) = std::sqrt(std::max(lambda, 0.0));
    if (!(lambda > 1e-24 * top) || top == 0) continue;
    Eigen::VectorXd u = Y * es.vectors.col(c) / sigma(c);
    // One re-orthogonalisation pass: the Gram route loses orthogonality for small singular values.
    for (int p = 0; p < filled; ++p) u -= U.col(p).dot(u) * U.col(p);
    u.normalize();
    Eigen::Index imax;
    u.cwiseAbs().maxCoeff(&imax);
    U.col(filled++) = u(imax) < 0 ? (-u).eval() : u;
  }
  for (Eigen::Index e = 0; filled < k && e < Y.rows(); ++e) {
    Eigen::VectorXd u = Eigen::VectorXd::Unit(Y.rows(), e);
    for (int p = 0; p < filled; ++p) u -= U.col(p).dot(u) * U.col(p);
    if (u.norm() > 0.5) U.col(filled++) = u.normalized();
  }
  return U;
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
