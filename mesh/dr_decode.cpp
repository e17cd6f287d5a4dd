#include "mesh/dr_decode.hpp"

#include <vector>

#include "autograd/error.hpp"

namespace mg::mesh {

DrDecoder::DrDecoder(const DrReference& ref)
    : V_(ref.V), ring_ptr_(ref.ring_ptr), ring_(ref.ring), weight_(ref.weight) {
  const int n = ref.n_vertices();
  if (n < 2) throw Error("DrDecoder: the reference needs at least 2 vertices");
  centroid_ = V_.colwise().mean();
  // The positive weights must connect the mesh, or L has a null space beyond the constants.
  std::vector<char> seen(size_t(n), 0);
  std::vector<int> stack = {0};
  seen[0] = 1;
  while (!stack.empty()) {
    int i = stack.back();
    stack.pop_back();
    for (int64_t k = ring_ptr_[size_t(i)]; k < ring_ptr_[size_t(i) + 1]; ++k) {
      int j = ring_[size_t(k)];
      if (weight_[size_t(k)] > 0 && !seen[size_t(j)]) seen[size_t(j)] = 1, stack.push_back(j);
    }
  }
  for (int i = 0; i < n; ++i)
    if (!seen[size_t(i)])
      throw Error(msg("DrDecoder: vertex ", i, " is not connected to vertex 0 by positive cotangent weights "
                      "(several components?): the reconstruction is not unique"));
  // L p' = b is singular only by translation. Fixing p'_0 = 0 (dropping row and column 0) gives the
  // same minimiser up to that translation, because the dropped equation is implied (sum_i b_i = 0);
  // the solution is then shifted to the reference centroid. Exact, and L stays sparse and SPD.
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(ring_.size() + size_t(n));
  for (int i = 1; i < n; ++i) {
    double d = 0;
    for (int64_t k = ring_ptr_[size_t(i)]; k < ring_ptr_[size_t(i) + 1]; ++k) {
      int j = ring_[size_t(k)];
      d += weight_[size_t(k)];
      if (j > 0) t.emplace_back(i - 1, j - 1, -weight_[size_t(k)]);
    }
    t.emplace_back(i - 1, i - 1, d);
  }
  Eigen::SparseMatrix<double> L(n - 1, n - 1);
  L.setFromTriplets(t.begin(), t.end());
  ldlt_.compute(L);
  if (ldlt_.info() != Eigen::Success)
    throw Error(msg("DrDecoder: Cholesky factorisation of the reference cotangent Laplacian failed (",
                    ldlt_.info() == Eigen::NumericalIssue ? "numerical issue" : "invalid input", ")"));
  if ((ldlt_.vectorD().array() <= 0).any())
    throw Error("DrDecoder: the reference cotangent Laplacian is not positive definite after fixing vertex 0");
}

Vertices DrDecoder::decode(const Features& features) const {
  const int n = n_vertices();
  if (features.rows() != n || features.cols() != kDrDims)
    throw Error(msg("DrDecoder::decode: features are ", features.rows(), " x ", features.cols(), ", expected ", n,
                    " x ", kDrDims));
  if (!features.allFinite()) throw Error("DrDecoder::decode: features contain NaN or Inf");
  std::vector<Eigen::Matrix3d> T{size_t(n)};
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) T[size_t(i)] = dr_transform(features.row(i).data());
  // b_i = sum_j c_ij 1/2 (T_i + T_j)(p_i - p_j): the right-hand side of L p' = b (SPEC §3).
  Eigen::Matrix<double, Eigen::Dynamic, 3> b(n - 1, 3);
#pragma omp parallel for schedule(static)
  for (int i = 1; i < n; ++i) {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for (int64_t k = ring_ptr_[size_t(i)]; k < ring_ptr_[size_t(i) + 1]; ++k) {
      int j = ring_[size_t(k)];
      Eigen::Vector3d e = (V_.row(i) - V_.row(j)).transpose();
      s += weight_[size_t(k)] * 0.5 * ((T[size_t(i)] + T[size_t(j)]) * e);
    }
    b.row(i - 1) = s.transpose();
  }
  Vertices P(n, 3);
  P.row(0).setZero();
#pragma omp parallel for schedule(static)
  for (int c = 0; c < 3; ++c) {
    Eigen::VectorXd x = ldlt_.solve(b.col(c));
    P.col(c).tail(n - 1) = x;
  }
  Eigen::RowVector3d shift = centroid_ - P.colwise().mean();
  P.rowwise() += shift;
  return P;
}

}  // namespace mg::mesh
