#pragma once
// Reconstruction and decomposition metrics of the paper's §4.2 (docs/evaluation.md), on plain arrays.
// Units are those of the positions (the dataset is in millimetres, so are the metrics),
// except E_sed, which is relative (dimensionless). E_sed lives in spatial_edge_difference.hpp.
#include <vector>

#include "mesh/types.hpp"

namespace mg::mesh {

// E_avd(M, M') = (1/|V|) Σ_v ‖v − v'‖₂ (paper §4.2.1).
//   V_orig, V_rec  #V by 3 positions of the original and reconstructed mesh (same #V ≥ 1).
// Throws mg::Error on mismatched shapes or an empty mesh.
double average_vertex_distance(const Vertices& V_orig, const Vertices& V_rec);

// E_avd over a vertex subset: (1/|S|) Σ_{v ∈ S} ‖v − v'‖₂ (the authors' front-face E_avd,
// src/measurement.py compute_distance). An empty subset means every vertex.
// Throws mg::Error on mismatched shapes, an empty mesh or an index out of range.
double average_vertex_distance(const Vertices& V_orig, const Vertices& V_rec, const std::vector<int>& subset);

// Spread of one group of meshes (paper eq. 9, "σ with vertex distance"): for each vertex v,
// the RMS distance of its K positions to their mean, sqrt((1/K) Σ_k ‖v_k − v̄‖²); then the mean
// over vertices. Same units as the positions.
//   group  K ≥ 1 meshes, each #V by 3 with the same #V.
// Throws mg::Error on an empty group or mismatched shapes.
double group_vertex_spread(const std::vector<Vertices>& group);

// E_id / E_exp (docs/evaluation.md): the group_vertex_spread of each group and their mean.
//   E_id:  groups[i] = meshes decoded from the identity branch for test identity i over all its
//          expressions.  E_exp: groups[j] = meshes decoded from the expression branch for
//          expression j over all test identities.
struct GroupSpread {
  std::vector<double> per_group;  // one value per group, in input order
  double mean = 0.0;              // mean of per_group
};
GroupSpread decomposition_error(const std::vector<std::vector<Vertices>>& groups);

// Mean and median of a set of per-mesh values (Table 1 reports both). Throw mg::Error when empty.
// The median of an even count is the mean of the two middle values.
double mean_of(const std::vector<double>& values);
double median_of(std::vector<double> values);

}  // namespace mg::mesh
