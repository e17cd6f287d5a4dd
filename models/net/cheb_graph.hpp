#pragma once
// The Chebyshev operator of a mesh (paper §3.2, docs/layers.md): L~ = 2 L / lambda_max - I with L = I - D^-1/2 A D^-1/2
// of the vertex adjacency of F, in the scalar type of the network.
#include <memory>

#include "layers/cheb_kernels.hpp"
#include "mesh/graph.hpp"

namespace mg::model {

// n_vertices, F (#F by 3) -> the shared graph every ChebConv of a model uses.
template <typename T>
std::shared_ptr<const nn::ChebGraph<T>> make_cheb_graph(int n_vertices, const mesh::Faces& F) {
  Csr<double> L = mesh::normalized_laplacian(mesh::adjacency(n_vertices, F));
  Csr<double> Ls = mesh::scaled_laplacian(L, mesh::lambda_max(L));
  return std::make_shared<const nn::ChebGraph<T>>(Ls.cast<T>());
}

}  // namespace mg::model
