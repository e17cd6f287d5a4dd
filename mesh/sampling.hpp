#pragma once
// The mesh sampling hierarchy of COMA (Ranjan et al., ECCV 2018, §3): a mesh down-sampled `levels`
// times by `factor` with quadric-error halfedge collapses (mesh/decimate.hpp), and between each
// level l and l+1 two sparse operators (docs/sampling.md):
//   D_l  #V(l+1) x #V(l): 0/1 selection, each coarse vertex takes the value of its fine original;
//   U_l  #V(l) x #V(l+1): each fine vertex as the barycentric coordinates of its closest point on the
//        coarse mesh; a vertex level l+1 keeps is one-hot on itself, so D_l U_l = I exactly.
// Deterministic: the same input gives a bit-identical hierarchy for any number of OpenMP threads.
#include <cstdint>
#include <string>
#include <vector>

#include "autograd/base/csr.hpp"
#include "mesh/types.hpp"

namespace mg::mesh {

struct SamplingOptions {
  int factor = 4;  // each level keeps ceil(V / factor) vertices of the one before; at least 2
  int levels = 4;  // down-samplings; at least 1
};

struct MeshLevel {
  Vertices V;
  Faces F;
};

struct MeshHierarchy {
  int factor = 4;
  std::vector<MeshLevel> levels;       // levels[0] = the input mesh; levels.size() == options.levels + 1
  std::vector<std::vector<int>> kept;  // kept[l]: indices into level l of the vertices level l+1 keeps (ascending)
  std::vector<Csr<double>> down;       // down[l]: D_l, #V(l+1) x #V(l)
  std::vector<Csr<double>> up;         // up[l]:   U_l, #V(l) x #V(l+1)
};

// Down-samples (V, F), each level from the one before (as COMA does), to exactly ceil(#V(l) / factor)
// vertices, or where the boundary loops allow no fewer, to at most 25 % more (docs/sampling.md). Throws mg::UsageError for factor < 2, levels < 1 or a level that would keep fewer than 4
// vertices; mg::Error for a non-finite position, a mesh the decimater rejects (non-manifold), or a
// level the decimater cannot reach (naming the level, the target and the fewest vertices reached).
MeshHierarchy build_hierarchy(const Vertices& V, const Faces& F, const SamplingOptions& options = {});

// D: the n_coarse x n_fine selection matrix of kept (ascending indices into the fine mesh).
Csr<double> downsampling_matrix(int64_t n_fine, const std::vector<int>& kept);

// U: the fine.rows() x coarse.rows() matrix whose row i holds the barycentric coordinates (clamped to
// the triangle, exact zeros dropped) of fine vertex i's closest point over all triangles of
// (coarse, coarse_F), ties going to the lowest face index; row kept[k] is one-hot on column k.
Csr<double> upsampling_matrix(const Vertices& fine, const Vertices& coarse, const Faces& coarse_F,
                              const std::vector<int>& kept);

// One safetensors file (layers/safetensors.hpp), written atomically: factor, every level's V and F,
// kept, and D and U as CSR arrays (docs/sampling.md, "File format").
void save_hierarchy(const MeshHierarchy& h, const std::string& path);

// Reads and validates all of it: shapes, index ranges, kept ascending and matching the levels'
// positions, D one-hot on kept, U rows in [0, 1] summing to 1. Throws mg::Error naming the file and
// what is wrong.
MeshHierarchy load_hierarchy(const std::string& path);

// Throws mg::Error naming `what`, the field and what was expected when (n_vertices, F) is not the
// topology of h.levels[0] (the mesh the hierarchy was built for).
void check_hierarchy_topology(const MeshHierarchy& h, int64_t n_vertices, const Faces& F, const std::string& what);

}  // namespace mg::mesh
