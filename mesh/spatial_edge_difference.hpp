#pragma once
// E_sed, the spatial edge difference of paper §4.2.1, eq. (7)-(8).
#include "mesh/types.hpp"

namespace mg::mesh {

struct SpatialEdgeDifference {
  Eigen::VectorXd sigma;  // #V: σ(v_i) of eq. (7), dimensionless; 0 for a vertex without edges
  double mean = 0.0;      // E_sed = (1/|V|) Σ_i σ(v_i), eq. (8)
};

// For every undirected edge e_ij of F, ed_ij = |‖e_ij‖ − ‖e'_ij‖| / ‖e_ij‖ (relative edge change);
// at each vertex the l_ij-weighted mean and standard deviation of ed over its 1-ring, with l_ij the
// edge length in the ORIGINAL mesh. A uniformly scaled copy has σ = 0 everywhere.
//   V_orig  #V by 3 original mesh M (defines the weights l_ij)
//   V_rec   #V by 3 reconstructed mesh M' (same topology)
//   F       #F by 3 shared faces (0-based)
// Throws mg::Error on mismatched shapes, a face index out of range, or a zero-length edge in M.
SpatialEdgeDifference spatial_edge_difference(const Vertices& V_orig, const Vertices& V_rec, const Faces& F);

}  // namespace mg::mesh
