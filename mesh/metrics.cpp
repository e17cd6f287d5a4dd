#include "mesh/metrics.hpp"

#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"

namespace mg::mesh {

double average_vertex_distance(const Vertices& V_orig, const Vertices& V_rec) {
  if (V_orig.rows() != V_rec.rows())
    throw Error(msg("E_avd: original has ", V_orig.rows(), " vertices but reconstruction has ", V_rec.rows()));
  if (V_orig.rows() == 0) throw Error("E_avd: empty mesh");
  // E_avd, paper §4.2.1
  return (V_orig - V_rec).rowwise().norm().mean();
}

double average_vertex_distance(const Vertices& V_orig, const Vertices& V_rec, const std::vector<int>& subset) {
  if (subset.empty()) return average_vertex_distance(V_orig, V_rec);
  if (V_orig.rows() != V_rec.rows())
    throw Error(msg("E_avd: original has ", V_orig.rows(), " vertices but reconstruction has ", V_rec.rows()));
  double sum = 0.0;
  for (size_t k = 0; k < subset.size(); ++k) {
    const int v = subset[k];
    if (v < 0 || v >= V_orig.rows())
      throw Error(msg("E_avd: subset[", k, "] = ", v, " is out of range [0, ", V_orig.rows(), ")"));
    sum += (V_orig.row(v) - V_rec.row(v)).norm();
  }
  return sum / double(subset.size());
}

double group_vertex_spread(const std::vector<Vertices>& group) {
  if (group.empty()) throw Error("group_vertex_spread: empty group");
  const long nv = group[0].rows();
  if (nv == 0) throw Error("group_vertex_spread: empty mesh");
  for (size_t k = 1; k < group.size(); ++k)
    if (group[k].rows() != nv)
      throw Error(msg("group_vertex_spread: mesh ", k, " has ", group[k].rows(), " vertices, mesh 0 has ", nv));
  Vertices mean = Vertices::Zero(nv, 3);
  for (const Vertices& M : group) mean += M;
  mean /= double(group.size());
  Eigen::VectorXd sq = Eigen::VectorXd::Zero(nv);
  for (const Vertices& M : group) sq += (M - mean).rowwise().squaredNorm();
  // σ of paper eq. (9) per vertex (population RMS), then the mean over vertices
  double sum = 0.0;
  for (long v = 0; v < nv; ++v) sum += std::sqrt(sq(v) / double(group.size()));
  return sum / double(nv);
}

GroupSpread decomposition_error(const std::vector<std::vector<Vertices>>& groups) {
  GroupSpread out;
  out.per_group.reserve(groups.size());
  for (size_t g = 0; g < groups.size(); ++g) {
    try {
      out.per_group.push_back(group_vertex_spread(groups[g]));
    } catch (const Error& e) { throw Error(msg("decomposition_error: group ", g, ": ", e.what())); }
  }
  out.mean = mean_of(out.per_group);  // E_id / E_exp
  return out;
}

double mean_of(const std::vector<double>& values) {
  if (values.empty()) throw Error("mean_of: no values");
  double s = 0.0;
  for (double v : values) s += v;
  return s / double(values.size());
}

double median_of(std::vector<double> values) {
  if (values.empty()) throw Error("median_of: no values");
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

}  // namespace mg::mesh
