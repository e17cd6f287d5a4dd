#include "mesh/rigid_align.hpp"

#include <cmath>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "autograd/base/error.hpp"

namespace mg::mesh {

RigidTransform rigid_align(const Vertices& X, const Vertices& Y, const std::vector<int>& subset, bool with_scale) {
  if (X.rows() != Y.rows()) throw Error(msg("rigid_align: X has ", X.rows(), " vertices but Y has ", Y.rows()));
  if (!X.allFinite() || !Y.allFinite()) throw Error("rigid_align: non-finite vertex position");
  const long n = subset.empty() ? X.rows() : static_cast<long>(subset.size());
  auto row = [&](long k) -> long {
    if (subset.empty()) return k;
    const int i = subset[k];
    if (i < 0 || i >= X.rows())
      throw Error(msg("rigid_align: subset[", k, "] = ", i, " is out of range [0, ", X.rows(), ")"));
    return i;
  };
  if (n < 3) throw Error(msg("rigid_align: need at least 3 points, got ", n));

  Eigen::RowVector3d cx = Eigen::RowVector3d::Zero(), cy = Eigen::RowVector3d::Zero();
  for (long k = 0; k < n; ++k) {
    cx += X.row(row(k));
    cy += Y.row(row(k));
  }
  cx /= double(n);
  cy /= double(n);
  // Cross-covariance H = Σ (x − cx)ᵀ (y − cy); R = V diag(1, 1, d) Uᵀ with H = U Σ Vᵀ.
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  double var_x = 0.0;
  for (long k = 0; k < n; ++k) {
    const Eigen::RowVector3d a = X.row(row(k)) - cx, b = Y.row(row(k)) - cy;
    H += a.transpose() * b;
    var_x += a.squaredNorm();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear (or coincident) points leave a rotation about their line undetermined.
  if (!(sv(1) > 1e-12 * std::max(sv(0), 1e-300)))
    throw Error(msg("rigid_align: the ", n, " points are collinear or coincident; rotation undetermined"));
  // Reflection guard: det(V Uᵀ) < 0 means the best orthogonal fit mirrors; flip the weakest axis.
  const double d = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Vector3d D(1.0, 1.0, d);
  RigidTransform T;
  T.R = svd.matrixV() * D.asDiagonal() * svd.matrixU().transpose();
  // Umeyama: s = tr(Σ D) / Σ‖x − cx‖².
  T.s = with_scale ? sv.dot(D) / var_x : 1.0;
  T.t = cy - T.s * cx * T.R.transpose();
  return T;
}

Vertices apply_rigid(const RigidTransform& T, const Vertices& X) {
  Vertices Y = T.s * X * T.R.transpose();
  Y.rowwise() += T.t;
  return Y;
}

Vertices align_to(const Vertices& X, const Vertices& Y, const std::vector<int>& subset, bool with_scale) {
  return apply_rigid(rigid_align(X, Y, subset, with_scale), X);
}

}  // namespace mg::mesh
