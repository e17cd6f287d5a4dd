#pragma once
// Cotangent weights of a triangle mesh (Pinkall & Polthier 1993; Meyer et al. 2003).
#include <Eigen/SparseCore>

#include "mesh/types.hpp"

namespace mg::mesh {

// #V by #V symmetric, zero diagonal: W(i, j) = 1/2 (cot alpha_ij + cot beta_ij), the angles opposite
// edge ij in its two faces (one face on a boundary edge), clamped at >= 0 (obtuse angles make the raw
// weight negative, which would break positive semi-definiteness). V: #V by 3, F: #F by 3.
Eigen::SparseMatrix<double> cotangent_weights(const Vertices& V, const Faces& F);

// The cotangent Laplacian, positive semi-definite sign convention (libigl's cotmatrix is its negative):
// L(i, j) = -W(i, j) for i != j, L(i, i) = sum_j W(i, j). Constants are in its null space.
Eigen::SparseMatrix<double> cotangent_laplacian(const Vertices& V, const Faces& F);
Eigen::SparseMatrix<double> laplacian_from_weights(const Eigen::SparseMatrix<double>& W);

}  // namespace mg::mesh
