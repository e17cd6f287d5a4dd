#pragma once
// Deformation transfer (Sumner & Popović 2004) between meshes of one shared topology.
//
// Source: per-triangle deformation gradients Q_t = Ṽ_t V_t⁻¹ of a source pair (neutral ->
// expression), where V_t = [v2−v1, v3−v1, v4−v1] and the 4th vertex v4 = v1 + n/√‖n‖,
// n = (v2−v1)×(v3−v1) (S&P §3). Target: the deformed vertices x and one free 4th vertex per
// triangle minimise Σ_t ‖X_t W_t⁻¹ − Q_t‖²_F (W_t the target neutral's frame; S&P eq. 5 with the
// identity correspondence, unweighted). The 4th vertices are eliminated in closed form (see the
// .cpp), leaving a sparse least-squares problem in the #V vertices whose normal matrix depends
// only on the target neutral. It is factored once (SimplicialLDLT) in the constructor; each
// transfer is one right-hand side (3 columns) and one back-solve.
//
// Translation: the energy only sees differences, so one vertex per connected component is pinned
// during the solve, and afterwards each component is shifted so that its centroid equals the
// target neutral's component centroid plus the source pair's centroid displacement on that
// component (components of the face graph, numbered in order of their lowest vertex). Since the energy is translation invariant per component, this is exactly the
// least-squares solution under that centroid constraint. Consequences: a neutral -> neutral pair
// returns the target neutral; with source neutral = target neutral the source expression is
// reproduced exactly.
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "mesh/types.hpp"

namespace mg::mesh {

// The source side of a transfer: one 3x3 gradient per triangle, independent of the target, so a
// data builder can compute it once per expression and apply it to many identities.
struct SourceGradients {
  std::vector<Eigen::Matrix3d> Q;  // #F deformation gradients Q_t (column-vector convention)
  Vertices centroid_shift;         // #components by 3: mean(deformed) − mean(neutral) per component
};

// Q_t for every triangle.
//   source_neutral, source_deformed  #V by 3 positions, same #V
//   F                                #F by 3 faces indexing both
// Throws mg::Error on shape mismatch, an index out of range or a zero-area triangle in
// source_neutral (its frame is not invertible) — the message names the triangle.
SourceGradients source_gradients(const Vertices& source_neutral, const Vertices& source_deformed, const Faces& F);

class DeformationTransfer {
 public:
  // target_neutral  #V by 3 positions of the mesh that receives deformations
  // F               #F by 3 faces shared by the target and every source mesh
  // Throws mg::Error on a bad index, non-finite positions, a zero-area target triangle, or a
  // failed factorisation. Unreferenced vertices are not allowed (they would be undetermined).
  DeformationTransfer(const Vertices& target_neutral, const Faces& F);

  // The target deformed like source_neutral -> source_deformed: #V by 3.
  Vertices transfer(const Vertices& source_neutral, const Vertices& source_deformed) const;
  // The same from precomputed gradients (must have #F entries for this topology).
  Vertices transfer(const SourceGradients& source) const;

  int vertex_count() const { return nv_; }
  int face_count() const { return nf_; }

 private:
  int nv_ = 0, nf_ = 0;
  Faces F_;
  std::vector<int> component_;                               // #V: connected component of each vertex
  Vertices target_centroid_;                                 // #components by 3
  std::vector<int> pinned_;                                  // #components: the lowest vertex of each component
  Vertices pinned_pos_;                                      // #components by 3: their target-neutral positions
  std::vector<int> unknown_of_;                              // #V: column in the reduced system, −1 if pinned
  Eigen::SparseMatrix<double, Eigen::RowMajor> At_;          // reduced Aᵀ: #unknowns by 3·#F
  Eigen::MatrixXd pinned_rhs_;                               // #unknowns by 3: Aᵀ A_p x_p (pinned columns of A)
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt_;  // factor of the reduced AᵀA
};

}  // namespace mg::mesh
