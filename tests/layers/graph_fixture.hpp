#pragma once
// Small irregular mesh graphs for the layer tests: a triangle strip (so no vertex is isolated) plus
// random extra triangles, turned into the scaled Laplacian L~ = 2 L / lambda_max - I with
// L = I - D^-1/2 A D^-1/2 (paper §3.2; docs/model.md). Built here, not via mesh/, to keep the tests of layers/ standalone.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "autograd/base/csr.hpp"

namespace mg::test {

inline Csr<double> scaled_laplacian_from_triangles(int64_t V, const std::vector<std::array<int32_t, 3>>& tris) {
  std::set<std::pair<int32_t, int32_t>> edges;
  for (auto& t : tris)
    for (int e = 0; e < 3; ++e) {
      int32_t a = t[size_t(e)], b = t[size_t((e + 1) % 3)];
      if (a == b) continue;
      edges.insert({a, b});
      edges.insert({b, a});
    }
  std::vector<double> deg(static_cast<size_t>(V), 0.0);
  for (auto& e : edges) deg[size_t(e.first)] += 1.0;
  // L = I - D^-1/2 A D^-1/2, stored with its diagonal.
  std::vector<Csr<double>::Entry> entries;
  for (int64_t v = 0; v < V; ++v) entries.push_back({v, int32_t(v), 1.0});
  for (auto& e : edges)
    entries.push_back({e.first, e.second, -1.0 / std::sqrt(deg[size_t(e.first)] * deg[size_t(e.second)])});
  Csr<double> L = Csr<double>::from_entries(V, V, std::move(entries));
  // lambda_max by power iteration (L is PSD with eigenvalues in [0, 2]).
  std::vector<double> x(static_cast<size_t>(V)), y(static_cast<size_t>(V));
  for (int64_t v = 0; v < V; ++v) x[size_t(v)] = 1.0 + 0.1 * double(v % 7);
  double lambda = 0;
  for (int it = 0; it < 500; ++it) {
    for (int64_t r = 0; r < V; ++r) {
      double s = 0;
      for (int64_t k = L.row_ptr[size_t(r)]; k < L.row_ptr[size_t(r + 1)]; ++k)
        s += L.val[size_t(k)] * x[size_t(L.col[size_t(k)])];
      y[size_t(r)] = s;
    }
    double n = 0;
    for (double t : y) n += t * t;
    n = std::sqrt(n);
    lambda = n;
    for (int64_t v = 0; v < V; ++v) x[size_t(v)] = y[size_t(v)] / n;
  }
  for (int64_t r = 0; r < V; ++r)
    for (int64_t k = L.row_ptr[size_t(r)]; k < L.row_ptr[size_t(r + 1)]; ++k)
      L.val[size_t(k)] = 2.0 * L.val[size_t(k)] / lambda - (L.col[size_t(k)] == r ? 1.0 : 0.0);
  return L;
}

// A strip of V-2 triangles plus `extra` random ones: irregular degrees, connected, deterministic.
inline Csr<double> small_mesh_graph(int64_t V, int extra, uint32_t seed) {
  std::vector<std::array<int32_t, 3>> tris;
  for (int32_t i = 0; i + 2 < V; ++i) tris.push_back({i, i + 1, i + 2});
  std::mt19937 gen(seed);
  for (int t = 0; t < extra; ++t)
    tris.push_back({int32_t(gen() % uint32_t(V)), int32_t(gen() % uint32_t(V)), int32_t(gen() % uint32_t(V))});
  return scaled_laplacian_from_triangles(V, tris);
}

// Deterministic values in [-1, 1) (std::mt19937 is specified bit for bit; no std distributions).
template <typename T>
std::vector<T> random_values(size_t n, uint32_t seed) {
  std::mt19937 gen(seed);
  std::vector<T> v(n);
  for (auto& x : v) x = T(double(gen()) / 4294967296.0 * 2.0 - 1.0);
  return v;
}

}  // namespace mg::test
