#pragma once
// Decimation that keeps a subset of the original vertices, so that a whole dataset of meshes
// with one topology is reduced consistently by indexing (apply_decimation).
//
// OpenMesh's Decimater performs halfedge collapses only (a vertex moves onto an existing
// neighbour, no new positions), ordered by the quadric error (ModQuadric), with normal-flip and
// aspect-ratio constraints so that no face folds over or degenerates. Collapses keep the mesh
// manifold (OpenMesh's topological link condition). Deterministic: same input -> same output.
#include <vector>

#include "mesh/types.hpp"

namespace mg::mesh {

struct DecimateOptions {
  // Boundary handling. 1: every boundary vertex is locked (the outline and the eye/mouth holes
  // survive exactly). k > 1: every k-th vertex along each boundary loop is locked and the others
  // may only collapse along the boundary (onto a boundary neighbour), so each loop becomes a
  // chord polygon through kept vertices. 0: no locking (OpenMesh still never collapses a boundary
  // vertex into the interior).
  int boundary_stride = 1;
  double max_normal_deviation_deg = 60.0;  // a collapse may not turn any face normal more than this
  // ModAspectRatio (binary): a collapse is legal if the worst aspect ratio (longest edge / its
  // height; equilateral = 1.15) of the changed faces stays below this, or does not get worse.
  double max_aspect_ratio = 8.0;
};

struct Decimation {
  std::vector<int> kept;  // #kept original vertex indices, strictly ascending
  Faces F;                // #F_small by 3 faces indexing into kept (0-based), orientation kept
};

// Reduce (V, F) to at most target_vertices vertices. If the constraints leave no legal collapse
// first, the result has more vertices: check kept.size().
//   V  #V by 3 positions (only the geometry that drives the collapse order)
//   F  #F by 3 faces; must be a manifold triangle mesh
// Throws mg::Error if OpenMesh rejects the mesh (non-manifold input), target_vertices < 3,
// an index is out of range, or the result would contain a degenerate face.
Decimation decimate(const Vertices& V, const Faces& F, int target_vertices, const DecimateOptions& options = {});

// decimate() that meets the target: exactly target_vertices when reachable, and never more than
// target_vertices · (1 + tolerance). With every boundary vertex locked (options.boundary_stride 1) a
// small target is out of reach (the ICT face keeps ~450 vertices for a target of 300), so the stride
// is raised (1, 2, 3, 4, 6, 8, 12, 16: every k-th boundary vertex locked, then none) until the result
// is within the tolerance; the first stride that gets there is used, so the result is deterministic.
// Throws mg::Error naming the target and the fewest vertices reached when no stride gets there.
Decimation decimate_to_target(const Vertices& V, const Faces& F, int target_vertices, double tolerance = 0.05,
                              DecimateOptions options = {});

// The kept rows of a full-resolution mesh with the original topology: #kept by 3.
// Throws mg::Error if an index of d.kept is out of range for V_full.
Vertices apply_decimation(const Vertices& V_full, const Decimation& d);

}  // namespace mg::mesh
