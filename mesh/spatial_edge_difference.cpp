#include "mesh/spatial_edge_difference.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "autograd/base/error.hpp"

namespace mg::mesh {

SpatialEdgeDifference spatial_edge_difference(const Vertices& V_orig, const Vertices& V_rec, const Faces& F) {
  const long nv = V_orig.rows();
  if (V_rec.rows() != nv)
    throw Error(msg("E_sed: original has ", nv, " vertices but reconstruction has ", V_rec.rows()));
  if (nv == 0) throw Error("E_sed: empty mesh");
  std::vector<std::pair<int, int>> edges;
  edges.reserve(3 * F.rows());
  for (long f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      int a = F(f, c), b = F(f, (c + 1) % 3);
      if (a < 0 || a >= nv || b < 0 || b >= nv)
        throw Error(msg("E_sed: face ", f, " has vertex index out of range [0, ", nv, ")"));
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

  // Per edge: l_ij (original length, the weight) and ed(e_ij, e'_ij) = |‖e‖ − ‖e'‖| / ‖e‖.
  const size_t ne = edges.size();
  std::vector<double> len(ne), ed(ne);
  for (size_t e = 0; e < ne; ++e) {
    auto [i, j] = edges[e];
    len[e] = (V_orig.row(i) - V_orig.row(j)).norm();
    if (!(len[e] > 0.0)) throw Error(msg("E_sed: edge (", i, ", ", j, ") has zero length in the original mesh"));
    ed[e] = std::abs(len[e] - (V_rec.row(i) - V_rec.row(j)).norm()) / len[e];
  }
  // Two passes over the edges (each edge feeds both ends): weighted mean, then weighted variance.
  Eigen::VectorXd wsum = Eigen::VectorXd::Zero(nv), mean = Eigen::VectorXd::Zero(nv), var = Eigen::VectorXd::Zero(nv);
  for (size_t e = 0; e < ne; ++e) {
    auto [i, j] = edges[e];
    wsum(i) += len[e], wsum(j) += len[e];
    mean(i) += len[e] * ed[e], mean(j) += len[e] * ed[e];
  }
  for (long v = 0; v < nv; ++v)
    if (wsum(v) > 0) mean(v) /= wsum(v);  // ēd(v_i)
  for (size_t e = 0; e < ne; ++e) {
    auto [i, j] = edges[e];
    var(i) += len[e] * (ed[e] - mean(i)) * (ed[e] - mean(i));
    var(j) += len[e] * (ed[e] - mean(j)) * (ed[e] - mean(j));
  }
  SpatialEdgeDifference out;
  out.sigma = Eigen::VectorXd::Zero(nv);
  double sum = 0.0;
  for (long v = 0; v < nv; ++v) {
    if (wsum(v) > 0) out.sigma(v) = std::sqrt(var(v) / wsum(v));  // σ(v_i), eq. (7)
    sum += out.sigma(v);
  }
  out.mean = sum / double(nv);  // E_sed, eq. (8)
  return out;
}

}  // namespace mg::mesh
