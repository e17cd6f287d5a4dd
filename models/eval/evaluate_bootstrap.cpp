// 95 % bootstrap intervals over test identities (docs/evaluation.md, "Intervals").
#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"
#include "autograd/rng.hpp"
#include "models/eval/evaluate.hpp"

namespace mg::eval {

namespace {

// Uniform integer in [0, n) by rejection (every value equally likely).
int below(ag::Rng& r, uint64_t n) {
  const uint64_t limit = ~uint64_t(0) - (~uint64_t(0) % n);
  uint64_t x;
  do x = r.next_u64();
  while (x >= limit);
  return int(x % n);
}

}  // namespace

std::vector<std::vector<int>> bootstrap_draws(int n, const Bootstrap& b) {
  if (n < 1 || b.resamples < 1)
    throw Error(msg("bootstrap: ", n, " identities, ", b.resamples, " resamples; need >= 1 each"));
  ag::Rng r(b.seed);
  std::vector<std::vector<int>> draws(size_t(b.resamples), std::vector<int>(size_t(n)));
  for (auto& d : draws)
    for (int& s : d) s = below(r, uint64_t(n));
  return draws;
}

Interval percentile_interval(std::vector<double> stats, double level) {
  if (stats.empty()) throw Error("bootstrap: no statistics");
  std::sort(stats.begin(), stats.end());
  // Linear interpolation between order statistics (R's type 7): q(p) at rank p (n − 1).
  auto q = [&](double p) {
    const double h = p * double(stats.size() - 1);
    const size_t lo = size_t(std::floor(h)), hi = std::min(lo + 1, stats.size() - 1);
    return stats[lo] + (h - double(lo)) * (stats[hi] - stats[lo]);
  };
  return {q(0.5 * (1.0 - level)), q(0.5 * (1.0 + level))};
}

Interval grouped_mean_interval(const std::vector<double>& values, const std::vector<int>& owner,
                               const std::vector<std::vector<int>>& draws, double level) {
  if (values.empty() || values.size() != owner.size())
    throw Error(msg("bootstrap: ", values.size(), " values for ", owner.size(), " owners"));
  const size_t n = draws.at(0).size();
  // Sums of (value − pivot) per group: a constant sample gives exactly the constant back.
  const double pivot = values[0];
  std::vector<double> sum(n, 0.0), count(n, 0.0);
  for (size_t k = 0; k < values.size(); ++k) {
    if (owner[k] < 0 || size_t(owner[k]) >= n)
      throw Error(msg("bootstrap: owner ", owner[k], " out of range [0, ", n, ")"));
    sum[size_t(owner[k])] += values[k] - pivot;
    count[size_t(owner[k])] += 1.0;
  }
  std::vector<double> stats;
  stats.reserve(draws.size());
  for (const auto& d : draws) {
    double s = 0.0, c = 0.0;
    for (int g : d) s += sum[size_t(g)], c += count[size_t(g)];
    if (c > 0) stats.push_back(pivot + s / c);
  }
  return percentile_interval(stats, level);
}

Interval expression_spread_interval(const std::vector<mesh::Vertices>& parts,
                                    const std::vector<std::vector<std::pair<int, int>>>& groups,
                                    const std::vector<std::vector<int>>& draws, double level) {
  const size_t n = draws.at(0).size();
  std::vector<double> stats;
  stats.reserve(draws.size());
  std::vector<double> mult(n);
  for (const auto& d : draws) {
    std::fill(mult.begin(), mult.end(), 0.0);
    for (int g : d) mult[size_t(g)] += 1.0;
    double total = 0.0;
    int used = 0;
    for (const auto& grp : groups) {
      // Weighted spread of the drawn identities' meshes of this expression (paper eq. 9).
      double w = 0.0;
      for (auto& [slot, k] : grp) w += mult[size_t(slot)];
      if (w == 0.0) continue;
      const long nv = parts[size_t(grp[0].second)].rows();
      mesh::Vertices mean = mesh::Vertices::Zero(nv, 3);
      Eigen::VectorXd sq = Eigen::VectorXd::Zero(nv);
      for (auto& [slot, k] : grp)
        if (mult[size_t(slot)] > 0) mean += mult[size_t(slot)] * parts[size_t(k)];
      mean /= w;
      for (auto& [slot, k] : grp)
        if (mult[size_t(slot)] > 0) sq += mult[size_t(slot)] * (parts[size_t(k)] - mean).rowwise().squaredNorm();
      total += (sq / w).cwiseSqrt().mean();
      ++used;
    }
    if (used > 0) stats.push_back(total / used);
  }
  return percentile_interval(stats, level);
}

}  // namespace mg::eval
