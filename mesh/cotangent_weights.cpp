#include "mesh/cotangent_weights.hpp"

#include <Eigen/Geometry>
#include <vector>

namespace mg::mesh {

Eigen::SparseMatrix<double> cotangent_weights(const Vertices& V, const Faces& F) {
  // Each face adds 1/2 cot(angle at corner k) to the edge opposite corner k; an interior edge gets
  // the halves of both faces, a boundary edge one. Summed by setFromTriplets (duplicates add).
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(size_t(F.rows()) * 6);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      int o = F(f, k), i = F(f, (k + 1) % 3), j = F(f, (k + 2) % 3);
      Eigen::Vector3d a = (V.row(i) - V.row(o)).transpose(), b = (V.row(j) - V.row(o)).transpose();
      double c = 0.5 * a.dot(b) / a.cross(b).norm();  // cot = cos / sin
      t.emplace_back(i, j, c);
      t.emplace_back(j, i, c);
    }
  Eigen::SparseMatrix<double> W(V.rows(), V.rows());
  W.setFromTriplets(t.begin(), t.end());
  // Clamp after summing: docs/dr.md clamps the weight ½(cot α + cot β), not each angle's term.
  for (int c = 0; c < W.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(W, c); it; ++it)
      if (it.value() < 0) it.valueRef() = 0;
  return W;
}

Eigen::SparseMatrix<double> laplacian_from_weights(const Eigen::SparseMatrix<double>& W) {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(size_t(W.nonZeros()) + size_t(W.rows()));
  Eigen::VectorXd deg = Eigen::VectorXd::Zero(W.rows());
  for (int c = 0; c < W.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(W, c); it; ++it) {
      t.emplace_back(it.row(), it.col(), -it.value());
      deg[it.row()] += it.value();
    }
  for (Eigen::Index i = 0; i < W.rows(); ++i) t.emplace_back(i, i, deg[i]);
  Eigen::SparseMatrix<double> L(W.rows(), W.cols());
  L.setFromTriplets(t.begin(), t.end());
  return L;
}

Eigen::SparseMatrix<double> cotangent_laplacian(const Vertices& V, const Faces& F) {
  return laplacian_from_weights(cotangent_weights(V, F));
}

}  // namespace mg::mesh
