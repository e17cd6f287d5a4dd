#pragma once
// Whole-face PCA model (docs/baselines.md, "PCA"): the comparison of COMA's own paper (Ranjan et
// al. 2018) for a mesh autoencoder, with as many components as the autoencoder has latent units.
//   M = mean + U c
// mean: the mean of ALL training meshes (every expression of every identity); U: the leading k
// principal directions of those meshes centred on the mean. There is no identity / expression
// split: c describes the whole face.
// A mesh is fitted by orthogonal projection onto mean + span(U), the least-squares c = U^T (m - mean)
// (U has orthonormal columns).
//
// Shapes (double): meshes is 3V by N, any column order, each flattened x0 y0 z0 x1 ...; U is 3V by k.
#include <Eigen/Core>

namespace mg::baselines {

struct PcaModel {
  int n_vertices = 0;
  int rank = 0;           // k after clamping to N - 1 and 3V
  Eigen::VectorXd mean;   // 3V
  Eigen::MatrixXd U;      // 3V by k, orthonormal columns, largest-magnitude entry of each positive
  Eigen::VectorXd sigma;  // k leading singular values of the centred data (descending; 0 past its rank)
};

// PCA via the N by N Gram matrix of the centred meshes: cost O(3V N^2 + N^3). Deterministic.
// Throws mg::Error when N < 2, rank < 1, 3V is not a positive multiple of 3 or a coordinate is not
// finite.
PcaModel fit_pca(const Eigen::MatrixXd& meshes, int rank);

// The coefficients c (k) of the orthogonal projection of mesh (3V) onto mean + span(U).
Eigen::VectorXd pca_fit_mesh(const PcaModel& m, const Eigen::VectorXd& mesh);
// mean + U c (3V).
Eigen::VectorXd pca_reconstruct(const PcaModel& m, const Eigen::VectorXd& coefficients);

}  // namespace mg::baselines
