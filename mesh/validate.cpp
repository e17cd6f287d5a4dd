#include "mesh/validate.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "autograd/base/error.hpp"

namespace mg::mesh {

namespace {

std::string face_text(const Faces& F, int f) {
  return msg("face ", f, " (vertices ", F(f, 0), ", ", F(f, 1), ", ", F(f, 2), ")");
}

}  // namespace

std::optional<MeshDefect> find_mesh_defect(const Vertices& V, const Faces& F) {
  const int nv = int(V.rows()), nf = int(F.rows());
  if (nf == 0) return MeshDefect{MeshDefect::NoFaces, -1, msg("no faces (", nv, " vertices)")};
  for (int v = 0; v < nv; ++v)
    if (!V.row(v).allFinite())
      return MeshDefect{
          MeshDefect::NonFinite, v,
          msg("vertex ", v, " has a non-finite coordinate (", V(v, 0), ", ", V(v, 1), ", ", V(v, 2), ")")};
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= nv)
        return MeshDefect{MeshDefect::IndexRange, f,
                          msg(face_text(F, f), " refers to vertex ", F(f, k), ", out of range [0, ", nv, ")")};
  for (int f = 0; f < nf; ++f) {
    Eigen::RowVector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    double l2 = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    bool repeated = F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2);
    // Relative to the longest edge, so the test does not depend on the mesh's units.
    if (repeated || (b - a).cross(c - a).norm() <= 1e-12 * l2)
      return MeshDefect{MeshDefect::ZeroArea, f, msg(face_text(F, f), " has zero area")};
  }
  // Directed edges sorted by (min, max, face): an undirected edge is a run of equal (min, max).
  struct E {
    int lo, hi, from, face;
  };
  std::vector<E> edges;
  edges.reserve(size_t(nf) * 3);
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      int a = F(f, k), b = F(f, (k + 1) % 3);
      edges.push_back({std::min(a, b), std::max(a, b), a, f});
    }
  std::sort(edges.begin(), edges.end(),
            [](const E& x, const E& y) { return std::tie(x.lo, x.hi, x.face) < std::tie(y.lo, y.hi, y.face); });
  // Report the offending edge whose last face comes first, i.e. in the order a reader meets them.
  std::optional<MeshDefect> best;
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
    const E& e = edges[i];
    std::optional<MeshDefect> d;
    if (j - i > 2) {
      d = MeshDefect{MeshDefect::NonManifoldEdge, edges[i + 2].face,
                     msg("edge (", e.lo, ", ", e.hi, ") is shared by ", j - i, " faces (", edges[i].face, ", ",
                         edges[i + 1].face, ", ", edges[i + 2].face, j - i > 3 ? ", ..." : "", "): non-manifold")};
    } else if (j - i == 2 && edges[i].from == edges[i + 1].from) {
      d = MeshDefect{MeshDefect::Orientation, edges[i + 1].face,
                     msg("faces ", edges[i].face, " and ", edges[i + 1].face, " both use the directed edge ", e.from,
                         " -> ", e.from == e.lo ? e.hi : e.lo, ": inconsistent orientation")};
    }
    if (d && (!best || d->element < best->element)) best = d;
    i = j;
  }
  return best;
}

void validate_mesh(const Vertices& V, const Faces& F, const std::string& name) {
  if (auto d = find_mesh_defect(V, F)) throw Error(msg(name, ": ", d->message));
}

}  // namespace mg::mesh
