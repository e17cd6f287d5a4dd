#pragma once
// Checks that a triangle mesh is usable by the geometry code (cotangent weights, DR, Laplacians).
#include <optional>
#include <string>

#include "mesh/types.hpp"

namespace mg::mesh {

// The first problem found, in this order: no faces; a non-finite coordinate; a face index out of
// range; a face with a repeated vertex or zero area (|cross| <= 1e-12 * longest edge^2); an edge
// shared by more than two faces; a directed edge used twice (inconsistent orientation).
struct MeshDefect {
  enum Kind { NoFaces, NonFinite, IndexRange, ZeroArea, NonManifoldEdge, Orientation } kind;
  int element = -1;     // the vertex (NonFinite) or face index (the others), 0-based
  std::string message;  // e.g. "face 17 (vertices 3, 3, 9) has zero area"
};

// V: #V by 3 positions, F: #F by 3 vertex indices. Returns nothing when the mesh is fine.
std::optional<MeshDefect> find_mesh_defect(const Vertices& V, const Faces& F);

// Throws mg::Error("NAME: <defect message>") for the first defect.
void validate_mesh(const Vertices& V, const Faces& F, const std::string& name);

}  // namespace mg::mesh
