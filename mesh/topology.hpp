#pragma once
// Combinatorial facts about a triangle mesh: same-topology checks, boundary loops, manifoldness.
#include <string>
#include <vector>

#include "mesh/types.hpp"

namespace mg::mesh {

// Empty when a and b have the same vertex count and identical face lists; otherwise the first
// difference, e.g. "vertex count 9409 vs 9408", "face count ...", "face 17: (1, 2, 3) vs (1, 3, 2)".
std::string same_topology(const Mesh& a, const Mesh& b);
std::string same_topology(int n_vertices_a, const Faces& Fa, int n_vertices_b, const Faces& Fb);

// Throws mg::Error("NAME_A and NAME_B have different topology: <difference>") unless same.
void require_same_topology(const Mesh& a, const std::string& name_a, const Mesh& b, const std::string& name_b);

// The boundary loops of F (#F by 3): each a vertex list in the order of the faces' winding,
// starting at its smallest vertex index; loops sorted by that first vertex. Assumes manifold edges;
// a boundary vertex with more than two boundary edges ends its loop where the walk closes.
std::vector<std::vector<int>> boundary_loops(const Faces& F);

struct TopologyReport {
  int vertices = 0, faces = 0, edges = 0;
  int isolated_vertices = 0;     // referenced by no face
  int nonmanifold_edges = 0;     // shared by more than two faces
  int nonmanifold_vertices = 0;  // whose faces form more than one fan
  int misoriented_edges = 0;     // a directed edge used by two faces
  int components = 0;            // connected components of the faces
  std::vector<std::vector<int>> boundary_loops;
  bool manifold() const { return nonmanifold_edges == 0 && nonmanifold_vertices == 0; }
  int euler_characteristic() const { return vertices - isolated_vertices - edges + faces; }
};

TopologyReport topology_report(int n_vertices, const Faces& F);

}  // namespace mg::mesh
