#pragma once
// The mesh as a graph, for the Chebyshev layers: adjacency, normalised and scaled Laplacians,
// the largest eigenvalue, and a bandwidth-reducing vertex order.
#include <vector>

#include "autograd/base/csr.hpp"
#include "mesh/types.hpp"

namespace mg::mesh {

// n_vertices by n_vertices symmetric 0/1 adjacency of the edges of F (#F by 3); no diagonal,
// columns ascending. Isolated vertices have empty rows.
Csr<double> adjacency(int n_vertices, const Faces& F);

// L = I - D^-1/2 A D^-1/2 for a symmetric adjacency A (Kipf & Welling / ChebNet, Defferrard 2016).
// Diagonal stored explicitly in every row (1 for a vertex with neighbours, 0 for an isolated one).
// Eigenvalues lie in [0, 2].
Csr<double> normalized_laplacian(const Csr<double>& A);

// Largest eigenvalue of a symmetric matrix by Lanczos with full reorthogonalisation; stops when
// the Ritz residual |beta_k s_k| <= tol * |lambda|. Throws mg::Error if not converged in max_iter steps.
double lambda_max(const Csr<double>& L, double tol = 1e-10, int max_iter = 500);

// 2 L / lambda_max - I: the Chebyshev argument, spectrum in [-1, 1]. Same pattern as L
// (diagonal explicit, columns ascending).
Csr<double> scaled_laplacian(const Csr<double>& L, double lambda_max);

// Reverse Cuthill-McKee order of a symmetric pattern: perm[new] = old. Each component starts at
// a pseudo-peripheral vertex of minimum degree; ties broken by index (deterministic).
std::vector<int> reverse_cuthill_mckee(const Csr<double>& A);

// inv[perm[k]] = k.
std::vector<int> inverse_permutation(const std::vector<int>& perm);

// P A P^T with perm[new] = old: B(i, j) = A(perm[i], perm[j]); columns re-sorted ascending.
Csr<double> permute_symmetric(const Csr<double>& A, const std::vector<int>& perm);

// Rows reordered: out.row(i) = X.row(perm[i]) (#V by d features or positions); faces remapped by inv.
Features permute_rows(const Features& X, const std::vector<int>& perm);
Mesh permute_vertices(const Mesh& m, const std::vector<int>& perm);

}  // namespace mg::mesh
