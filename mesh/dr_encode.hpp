#pragma once
// Deformation representation (DR) encode (paper §3.1, after Gao et al.; docs/dr.md): per vertex,
// the deformation gradient T_i of the 1-ring relative to a reference mesh, split T_i = R_i S_i,
// stored as 9 numbers [S00-1, S01, S02, S11-1, S12, S22-1, theta*w_x, theta*w_y, theta*w_z].
#include <Eigen/Core>
#include <array>
#include <vector>

#include "mesh/types.hpp"

namespace mg::mesh {

struct DrOptions {
  // docs/dr.md: add c̄_i ||n'_i - T_i n_i||^2 (n = area-weighted unit normal * mean 1-ring edge length)
  // so that flat 1-rings do not make the 3x3 system singular. Without it T_i uses the pseudo-inverse.
  bool normal_term = true;
  // Rotation angles within this of pi have an ambiguous axis sign; it is chosen to agree with the
  // 1-ring (closest to the neighbours' mean log). Flipping moves the rotation by <= 2 * pi_window rad.
  double pi_window = 1e-6;
};

constexpr int kDrDims = 9;

// Everything encode and decode need from the reference mesh, computed once.
struct DrReference {
  Vertices V;  // #V by 3 reference positions p_i
  Faces F;     // #F by 3
  DrOptions opt;
  std::vector<int64_t> ring_ptr;       // #V + 1 offsets: the 1-ring of i is ring[ring_ptr[i] .. ring_ptr[i+1])
  std::vector<int> ring;               // neighbour j, ascending
  std::vector<double> weight;          // c_ij, cotangent weight of edge ij (clamped >= 0), per ring entry
  std::vector<double> cbar;            // #V: c̄_i, mean of the ring weights (0 without the normal term)
  Vertices normal;                     // #V by 3: n_i (scaled normal of the reference; zero without the normal term)
  std::vector<Eigen::Matrix3d> A_inv;  // #V: (sum_j c_ij e_ij e_ij^T + c̄_i n_i n_i^T)^-1 (pseudo-inverse if singular)
  std::vector<int64_t> vf_ptr;         // #V + 1 offsets into vf: the faces around each vertex
  std::vector<int> vf;

  int n_vertices() const { return int(V.rows()); }
};

// V: #V by 3, F: #F by 3 (validated: throws mg::Error on a defect or on a vertex whose
// cotangent weights are all zero).
DrReference make_dr_reference(const Vertices& V, const Faces& F, const DrOptions& opt = {});

// V_def: #V by 3 positions of a mesh with the reference's topology. Returns #V by 9 DR features.
// Parallel over vertices (OpenMP, static schedule); bit-identical for the same input and threads.
Features dr_encode(const DrReference& ref, const Vertices& V_def);

// E_T: the per-vertex deformation gradients T_i of docs/dr.md before the polar decomposition,
// T_i = (sum_j c_ij e'_ij e_ij^T + c̄_i n'_i n_i^T) A_i^-1 (the normal term only if ref.opt has it).
// V_def: #V by 3 (not checked for finiteness). Returns #V matrices; T_i is exactly I where the
// 1-ring is the reference's. Shared by dr_encode and the refinement of DrDecoder::decode.
// Parallel over vertices (OpenMP, static schedule), deterministic.
std::vector<Eigen::Matrix3d> deformation_gradients(const DrReference& ref, const Vertices& V_def);

// Rotation log with theta in [0, pi]: returns theta * w. Exact 0 for the identity.
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R);
// Rodrigues: exp of the rotation vector r = theta * w.
Eigen::Matrix3d rotation_exp(const Eigen::Vector3d& r);
// Its derivatives dR/dr_k, k = 0, 1, 2, of the same Rodrigues formula (series near 0); for the
// gradient of the decode (DrDecoder::plain_decode_vjp).
std::array<Eigen::Matrix3d, 3> rotation_exp_derivatives(const Eigen::Vector3d& r);

// Polar decomposition T = R S with R a proper rotation (det +1) and S symmetric, via Eigen's 3x3 SVD.
void polar_decomposition(const Eigen::Matrix3d& T, Eigen::Matrix3d& R, Eigen::Matrix3d& S);

// The 3x3 T_i = exp(theta w) S_i of one row of DR features (9 values).
Eigen::Matrix3d dr_transform(const double* features9);

// Area-weighted unit vertex normals of (V, F), each scaled by the vertex's mean 1-ring edge
// length (ring/ring_ptr as in DrReference). #V by 3.
Vertices scaled_vertex_normals(const DrReference& ref, const Vertices& V);

}  // namespace mg::mesh
