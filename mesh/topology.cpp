#include "mesh/topology.hpp"

#include <algorithm>
#include <numeric>
#include <tuple>

#include "autograd/base/error.hpp"

namespace mg::mesh {

std::string same_topology(int na, const Faces& Fa, int nb, const Faces& Fb) {
  if (na != nb) return msg("vertex count ", na, " vs ", nb);
  if (Fa.rows() != Fb.rows()) return msg("face count ", Fa.rows(), " vs ", Fb.rows());
  for (Eigen::Index f = 0; f < Fa.rows(); ++f)
    if (Fa.row(f) != Fb.row(f))
      return msg("face ", f, ": (", Fa(f, 0), ", ", Fa(f, 1), ", ", Fa(f, 2), ") vs (", Fb(f, 0), ", ", Fb(f, 1), ", ",
                 Fb(f, 2), ")");
  return "";
}

std::string same_topology(const Mesh& a, const Mesh& b) {
  return same_topology(int(a.V.rows()), a.F, int(b.V.rows()), b.F);
}

void require_same_topology(const Mesh& a, const std::string& name_a, const Mesh& b, const std::string& name_b) {
  std::string d = same_topology(a, b);
  if (!d.empty()) throw Error(msg(name_a, " and ", name_b, " have different topology: ", d));
}

namespace {

struct Half {
  int from, to, face;
};

// Directed edges sorted by (from, to).
std::vector<Half> sorted_halfedges(const Faces& F) {
  std::vector<Half> h;
  h.reserve(size_t(F.rows()) * 3);
  for (int f = 0; f < int(F.rows()); ++f)
    for (int k = 0; k < 3; ++k) h.push_back({F(f, k), F(f, (k + 1) % 3), f});
  std::sort(h.begin(), h.end(), [](const Half& a, const Half& b) {
    return std::tie(a.from, a.to, a.face) < std::tie(b.from, b.to, b.face);
  });
  return h;
}

bool has_half(const std::vector<Half>& h, int from, int to) {
  auto it = std::lower_bound(h.begin(), h.end(), Half{from, to, -1}, [](const Half& a, const Half& b) {
    return std::tie(a.from, a.to) < std::tie(b.from, b.to);
  });
  return it != h.end() && it->from == from && it->to == to;
}

int find_root(std::vector<int>& p, int x) {
  while (p[x] != x) x = p[x] = p[p[x]];
  return x;
}

}  // namespace

std::vector<std::vector<int>> boundary_loops(const Faces& F) {
  auto h = sorted_halfedges(F);
  // A boundary halfedge a -> b has no b -> a; follow them b -> next, taking the smallest unused.
  std::vector<std::pair<int, int>> bnd;
  for (const Half& e : h)
    if (!has_half(h, e.to, e.from)) bnd.push_back({e.from, e.to});
  std::sort(bnd.begin(), bnd.end());
  std::vector<bool> used(bnd.size(), false);
  std::vector<std::vector<int>> loops;
  for (size_t s = 0; s < bnd.size(); ++s) {
    if (used[s]) continue;
    std::vector<int> loop;
    size_t cur = s;
    while (!used[cur]) {
      used[cur] = true;
      loop.push_back(bnd[cur].first);
      int next = bnd[cur].second;
      auto it = std::lower_bound(bnd.begin(), bnd.end(), std::make_pair(next, -1));
      while (it != bnd.end() && it->first == next && used[size_t(it - bnd.begin())]) ++it;
      if (it == bnd.end() || it->first != next) break;
      cur = size_t(it - bnd.begin());
    }
    auto m = std::min_element(loop.begin(), loop.end());
    std::rotate(loop.begin(), m, loop.end());
    loops.push_back(loop);
  }
  std::sort(loops.begin(), loops.end(), [](const auto& a, const auto& b) { return a.front() < b.front(); });
  return loops;
}

TopologyReport topology_report(int n_vertices, const Faces& F) {
  TopologyReport r;
  r.vertices = n_vertices;
  r.faces = int(F.rows());
  auto h = sorted_halfedges(F);
  for (size_t i = 1; i < h.size(); ++i)
    if (h[i].from == h[i - 1].from && h[i].to == h[i - 1].to) ++r.misoriented_edges;
  // Undirected edges and how many faces use each.
  std::vector<std::pair<int, int>> und;
  und.reserve(h.size());
  for (const Half& e : h) und.push_back({std::min(e.from, e.to), std::max(e.from, e.to)});
  std::sort(und.begin(), und.end());
  for (size_t i = 0; i < und.size();) {
    size_t j = i;
    while (j < und.size() && und[j] == und[i]) ++j;
    ++r.edges;
    if (j - i > 2) ++r.nonmanifold_edges;
    i = j;
  }
  // Components by union-find over face corners; vertex fans by union-find of faces around each vertex.
  std::vector<int> parent(size_t(std::max(n_vertices, 0)));
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<int> used(parent.size(), 0);
  for (int f = 0; f < r.faces; ++f)
    for (int k = 0; k < 3; ++k) {
      int a = F(f, k), b = F(f, (k + 1) % 3);
      if (a < 0 || b < 0 || a >= n_vertices || b >= n_vertices) throw Error(msg("face ", f, " index out of range"));
      used[size_t(a)] = 1;
      parent[size_t(find_root(parent, a))] = find_root(parent, b);
    }
  for (int v = 0; v < n_vertices; ++v) {
    if (!used[size_t(v)]) ++r.isolated_vertices;
    else if (find_root(parent, v) == v) ++r.components;
  }
  // A vertex is manifold when its incident faces are connected through shared edges at it (one fan).
  std::vector<std::vector<int>> vf(size_t(std::max(n_vertices, 0)));
  for (int f = 0; f < r.faces; ++f)
    for (int k = 0; k < 3; ++k) vf[size_t(F(f, k))].push_back(f);
  for (int v = 0; v < n_vertices; ++v) {
    auto& fs = vf[size_t(v)];
    if (fs.size() < 2) continue;
    std::vector<int> p(fs.size());
    std::iota(p.begin(), p.end(), 0);
    auto other = [&](int f, int which) {  // the two other corners of face f around v
      int k = F(f, 0) == v ? 0 : F(f, 1) == v ? 1 : 2;
      return F(f, (k + 1 + which) % 3);
    };
    for (size_t a = 0; a < fs.size(); ++a)
      for (size_t b = a + 1; b < fs.size(); ++b)
        for (int x = 0; x < 2; ++x)
          for (int y = 0; y < 2; ++y)
            if (other(fs[a], x) == other(fs[b], y)) p[size_t(find_root(p, int(a)))] = find_root(p, int(b));
    int fans = 0;
    for (size_t a = 0; a < fs.size(); ++a) fans += find_root(p, int(a)) == int(a);
    if (fans > 1) ++r.nonmanifold_vertices;
  }
  r.boundary_loops = boundary_loops(F);
  return r;
}

}  // namespace mg::mesh
