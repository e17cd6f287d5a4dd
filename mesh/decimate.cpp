#include "mesh/decimate.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

// OpenMesh's VectorT has an uninitialising default constructor; GCC 12 flags its property
// push_back (inlined here) as maybe-uninitialized. The values are always assigned before use.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include "autograd/base/error.hpp"
#include "mesh/validate.hpp"

namespace mg::mesh {
namespace {

struct DoubleTraits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};
using OMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

OMesh to_openmesh(const Vertices& V, const Faces& F) {
  OMesh m;
  m.reserve(V.rows(), 3 * F.rows(), F.rows());
  for (long v = 0; v < V.rows(); ++v) m.add_vertex(OMesh::Point(V(v, 0), V(v, 1), V(v, 2)));
  for (long f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c)
      if (F(f, c) < 0 || F(f, c) >= V.rows())
        throw Error(msg("decimate: face ", f, " vertex ", c, " = ", F(f, c), " is out of range [0, ", V.rows(), ")"));
    if (!m.add_face(m.vertex_handle(F(f, 0)), m.vertex_handle(F(f, 1)), m.vertex_handle(F(f, 2))).is_valid())
      throw Error(msg("decimate: face ", f, " (", F(f, 0), ", ", F(f, 1), ", ", F(f, 2),
                      ") makes the mesh non-manifold or repeats a face"));
  }
  return m;
}

// Locks every stride-th vertex along each boundary loop (stride 1: all of them). Loops are
// walked from their lowest vertex, in order of that vertex, so the choice is deterministic.
void lock_boundary(OMesh& m, int stride) {
  std::vector<char> seen(m.n_vertices(), 0);
  for (auto v : m.vertices()) {
    if (seen[v.idx()] || !m.is_boundary(v)) continue;
    auto h0 = m.halfedge_handle(v);  // OpenMesh keeps a boundary vertex's outgoing halfedge on the boundary
    auto h = h0;
    int k = 0;
    do {
      auto u = m.from_vertex_handle(h);
      seen[u.idx()] = 1;
      if (k++ % stride == 0) m.status(u).set_locked(true);
      h = m.next_halfedge_handle(h);
    } while (h != h0);
  }
}

}  // namespace

Decimation decimate(const Vertices& V, const Faces& F, int target_vertices, const DecimateOptions& options) {
  if (target_vertices < 3) throw Error(msg("decimate: target_vertices = ", target_vertices, ", expected at least 3"));
  if (options.boundary_stride < 0)
    throw Error(msg("decimate: boundary_stride = ", options.boundary_stride, ", expected >= 0"));
  if (!V.allFinite()) throw Error("decimate: non-finite vertex position");
  OMesh m = to_openmesh(V, F);
  m.request_vertex_status();
  m.request_edge_status();
  m.request_face_status();
  m.request_face_normals();
  m.update_face_normals();
  if (options.boundary_stride > 0) lock_boundary(m, options.boundary_stride);

  using Decimater = OpenMesh::Decimater::DecimaterT<OMesh>;
  Decimater dec(m);
  OpenMesh::Decimater::ModQuadricT<OMesh>::Handle quadric;  // the priority: quadric error of v0 at p1
  OpenMesh::Decimater::ModNormalFlippingT<OMesh>::Handle flip;
  OpenMesh::Decimater::ModAspectRatioT<OMesh>::Handle aspect;
  dec.add(quadric);
  dec.add(flip);
  dec.add(aspect);
  dec.module(quadric).unset_max_err();
  dec.module(flip).set_max_normal_deviation(options.max_normal_deviation_deg);
  dec.module(aspect).set_aspect_ratio(static_cast<float>(options.max_aspect_ratio));
  dec.module(aspect).set_binary(true);
  if (!dec.initialize()) throw Error("decimate: OpenMesh decimater failed to initialise");
  dec.decimate_to(static_cast<size_t>(target_vertices));

  // Not garbage-collected: surviving handles keep their original indices, in ascending order.
  Decimation out;
  std::vector<int> new_index(m.n_vertices(), -1);
  for (auto v : m.vertices()) {  // skips deleted vertices
    new_index[v.idx()] = static_cast<int>(out.kept.size());
    out.kept.push_back(v.idx());
  }
  std::vector<int> tri;
  for (auto f : m.faces())
    for (auto v : m.fv_range(f)) tri.push_back(new_index[v.idx()]);
  out.F = Eigen::Map<const Faces>(tri.data(), static_cast<long>(tri.size() / 3), 3);
  // The constraints should make this impossible; check rather than return a mesh DR cannot use.
  if (auto defect = find_mesh_defect(apply_decimation(V, out), out.F))
    throw Error(msg("decimate: the reduced mesh is invalid: ", defect->message));
  return out;
}

Decimation decimate_to_target(const Vertices& V, const Faces& F, int target_vertices, double tolerance,
                              DecimateOptions options) {
  if (!(tolerance >= 0)) throw Error(msg("decimate: tolerance = ", tolerance, ", expected >= 0"));
  const double limit = double(target_vertices) * (1.0 + tolerance);
  size_t fewest = size_t(V.rows());
  const int first = std::max(1, options.boundary_stride);
  // Last, no lock at all (0): each boundary loop may then shrink towards a triangle.
  for (int stride : {1, 2, 3, 4, 6, 8, 12, 16, 0}) {
    if (stride != 0 && stride < first) continue;
    options.boundary_stride = stride;
    Decimation d = decimate(V, F, target_vertices, options);
    if (double(d.kept.size()) <= limit) return d;
    fewest = std::min(fewest, d.kept.size());
  }
  throw Error(msg("decimate: cannot reach ", target_vertices, " vertices (within ", tolerance * 100,
                  " %) even with no boundary vertex locked; the fewest reached is ", fewest));
}

Vertices apply_decimation(const Vertices& V_full, const Decimation& d) {
  for (size_t k = 0; k < d.kept.size(); ++k)
    if (d.kept[k] < 0 || d.kept[k] >= V_full.rows())
      throw Error(msg("apply_decimation: kept[", k, "] = ", d.kept[k], " is out of range for a mesh of ", V_full.rows(),
                      " vertices"));
  return V_full(d.kept, Eigen::all);
}

}  // namespace mg::mesh
