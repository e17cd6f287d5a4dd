// The adjoint of the plain DR decode (dr_decode.hpp): forward p' = centre(L^-1 b(T)), T_i =
// exp(r_i) S_i from each vertex's 9 features; backward below, in the forward's reverse order.
#include <vector>

#include "autograd/base/error.hpp"
#include "mesh/dr_decode.hpp"

namespace mg::mesh {

Features DrDecoder::plain_decode_vjp(const Features& features, const Vertices& dP) const {
  const int n = n_vertices();
  if (features.rows() != n || features.cols() != kDrDims || dP.rows() != n || dP.cols() != 3)
    throw Error(msg("DrDecoder::plain_decode_vjp: features ", features.rows(), " x ", features.cols(), " and dP ",
                    dP.rows(), " x ", dP.cols(), ", expected ", n, " x ", kDrDims, " and ", n, " x 3"));
  // Centring p' = P + 1 (c - mean P) is a projection: its adjoint removes dP's mean.
  const Vertices dPc = dP.rowwise() - dP.colwise().mean();
  // P = [0; L^-1 b] with L symmetric: dL/db = L^-1 dP[1:], one solve with the same factor.
  const Vertices lambda = solve(dPc.bottomRows(n - 1));
  // b_i = 1/2 (T_i s_i + sum_k T_j(k) w_k) for i >= 1 (right_hand_side): each term's
  // dL/dT = 1/2 lambda_i (.)^T lands on T_i and on each ring neighbour's T_j. Serial: one order.
  std::vector<Eigen::Matrix3d> dT(size_t(n), Eigen::Matrix3d::Zero());
  for (int i = 1; i < n; ++i) {
    const Eigen::Vector3d l = 0.5 * lambda.row(i).transpose();
    dT[size_t(i)].noalias() += l * ring_edge_sum_.row(i);
    for (int64_t k = ref_.ring_ptr[size_t(i)]; k < ref_.ring_ptr[size_t(i) + 1]; ++k)
      dT[size_t(ref_.ring[size_t(k)])].noalias() += l * weighted_edge_.row(k);
  }
  // T = R S: dL/dS = R^T dT (symmetric S: off-diagonal features get both entries), dL/dr_k =
  // <dT S^T, dR/dr_k> (Frobenius).
  Features out(n, kDrDims);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Features::ConstRowXpr fr = features.row(i);
    Eigen::Matrix3d S;
    S << 1 + fr(0), fr(1), fr(2), fr(1), 1 + fr(3), fr(4), fr(2), fr(4), 1 + fr(5);
    const Eigen::Vector3d r(fr(6), fr(7), fr(8));
    const Eigen::Matrix3d gS = rotation_exp(r).transpose() * dT[size_t(i)];
    const Eigen::Matrix3d gR = dT[size_t(i)] * S.transpose();
    const auto dR = rotation_exp_derivatives(r);
    out(i, 0) = gS(0, 0), out(i, 1) = gS(0, 1) + gS(1, 0), out(i, 2) = gS(0, 2) + gS(2, 0);
    out(i, 3) = gS(1, 1), out(i, 4) = gS(1, 2) + gS(2, 1), out(i, 5) = gS(2, 2);
    for (int k = 0; k < 3; ++k) out(i, 6 + k) = (gR.array() * dR[size_t(k)].array()).sum();
  }
  return out;
}

}  // namespace mg::mesh
