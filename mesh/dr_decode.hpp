#pragma once
// DR decode (paper §3.1, docs/dr.md): positions p' minimising sum_i sum_j c_ij ||(p'_i - p'_j) - 1/2 (T_i + T_j)(p_i - p_j)||^2
// (the plain solve D(T)), then a fixed-point refinement that makes decode invert dr_encode:
//   p_0 = D(T*),  p_{k+1} = p_k + D(T* - E_T(p_k)),
// with E_T = deformation_gradients (dr_encode.hpp) and D applied to the residual field (the right-hand
// side is linear in T; updates keep the centroid). The normal equations are L p' = b with L the
// reference cotangent Laplacian, factored once here; every step is one right-hand side + back-solve.
// The fixed point is a mesh whose E_T is T*, so for T* = dr_encode(M) it is M. Measured on the ICT
// face (docs/dr.md), E_avd of decode(encode(M)) / bbox diagonal, max over the 53 expressions and
// 10 random identities: 2.5e-4 plain, 1.02e-4 after 1 step, 7.6e-5 after 2 (the default), 6.6e-5
// after 3 (later steps remove only ~12% each); rigid motions and uniform scalings stay exact
// (< 1e-14) with or without the steps. On a noisy field (no mesh's DR) the steps still converge.
#include <Eigen/SparseCholesky>

#include "mesh/dr_encode.hpp"

namespace mg::mesh {

struct DecodeOptions {
  // Refinement steps after the plain solve; 0 is the plain least-squares decode.
  // 2 is the fewest that keep every ICT round trip within 1e-4 x diameter (docs/dr.md).
  int iterations = 2;
  // Stop early once the mean vertex update is below tolerance x the reference's bbox diagonal.
  double tolerance = 1e-7;
};

// What a decode did: steps taken and the last step's mean vertex update / bbox diagonal (0 if none).
struct DecodeReport {
  int iterations = 0;
  double last_update = 0;
};

class DrDecoder {
 public:
  // Factors the reference cotangent Laplacian with vertex 0 removed (SimplicialLDLT). Throws
  // mg::Error if the factorisation reports a problem (e.g. a disconnected weight graph).
  // Keeps a copy of ref (E_T needs its A_i^-1, normals and rings).
  explicit DrDecoder(const DrReference& ref);

  // features: #V by 9 DR (as dr_encode returns). Returns #V by 3 positions whose centroid is the
  // reference centroid. Throws mg::Error on a wrong shape, NaN/Inf, or options out of range.
  // Thread-safe (const); parallel over vertices and the 3 coordinate solves; deterministic.
  Vertices decode(const Features& features, const DecodeOptions& opt = {}, DecodeReport* report = nullptr) const;

  // Many meshes: one mesh per thread (OpenMP over the list, each decode serial inside), which keeps
  // both cores busy where one decode's 3 coordinate solves cannot. Each result is bit-identical to
  // decode(features[i], opt). Throws (after the loop) the first mesh's error, naming its index.
  std::vector<Vertices> decode_batch(const std::vector<Features>& features, const DecodeOptions& opt = {}) const;

  // The gradient of the plain decode (iterations = 0) at `features`: given dP = dL/dp' (#V by 3),
  // returns dL/dfeatures (#V by 9). The plain decode is p' = centre(L^-1 b(T(features))), linear
  // in T, so the adjoint is one more solve with the same factor (L is symmetric): λ = L^-1 (dP
  // centred), dL/dT_i from b's two terms, then through T_i = exp(r_i) S_i. The refinement steps are
  // not differentiated: a fit through this gradient minimises the plain decode's error (docs/dr.md,
  // "Gradient of the decode"). Deterministic (a serial scatter over the rings).
  Features plain_decode_vjp(const Features& features, const Vertices& dP) const;

  int n_vertices() const { return ref_.n_vertices(); }

 private:
  using Rhs = Eigen::Matrix<double, Eigen::Dynamic, 3>;  // #V-1 by 3 (vertex 0 dropped)
  // b_i = sum_j c_ij 1/2 (T_i + T_j)(p_i - p_j) for i >= 1.
  Rhs right_hand_side(const std::vector<Eigen::Matrix3d>& T) const;
  // L x = b with p_0 = 0; returns #V by 3 (not yet centred).
  Vertices solve(const Rhs& b) const;

  DrReference ref_;
  Vertices weighted_edge_;  // per ring entry (ref_.ring order): c_ij e_ij = c_ij (p_i - p_j)
  Vertices ring_edge_sum_;  // #V by 3: sum_j c_ij e_ij
  Eigen::RowVector3d centroid_;
  double diameter_ = 0;  // bbox diagonal of the reference, the scale of DecodeOptions::tolerance
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt_;  // L without row/column 0
  Eigen::VectorXd d_;                                        // its D
};

}  // namespace mg::mesh
