#pragma once
// DR decode, SPEC §3: positions p' minimising sum_i sum_j c_ij ||(p'_i - p'_j) - 1/2 (T_i + T_j)(p_i - p_j)||^2.
// The normal equations are L p' = b with L the reference cotangent Laplacian; L is factored once here.
#include <Eigen/SparseCholesky>

#include "mesh/dr_encode.hpp"

namespace mg::mesh {

class DrDecoder {
 public:
  // Factors the reference cotangent Laplacian with vertex 0 removed (SimplicialLDLT). Throws
  // mg::Error if the factorisation reports a problem (e.g. a disconnected weight graph).
  explicit DrDecoder(const DrReference& ref);

  // features: #V by 9 DR (as dr_encode returns). Returns #V by 3 positions whose centroid is the
  // reference centroid. Thread-safe (const); parallel over vertices and the 3 coordinate solves.
  Vertices decode(const Features& features) const;

  int n_vertices() const { return int(V_.rows()); }

 private:
  Vertices V_;                          // reference positions
  std::vector<int64_t> ring_ptr_;
  std::vector<int> ring_;
  std::vector<double> weight_;
  Eigen::RowVector3d centroid_;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt_;  // L without row/column 0
};

}  // namespace mg::mesh
