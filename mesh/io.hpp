#pragma once
// Reading and writing triangle meshes: OBJ, OFF, PLY (PLY with optional per-vertex colours).
// The format is chosen by the extension (case-insensitive). Polygons are fan-triangulated
// (a, b, c, d) -> (a, b, c), (a, c, d); vertex order is exactly the file's, isolated vertices kept.
//
// OpenMesh parses every format. Its importer/exporter pass positions as float (BaseImporter::add_vertex
// takes a Vec3f), so for the text formats OBJ and OFF the positions are taken from our own
// double-precision scan of the file and written with round-trip precision (%.17g); the scan's face
// list is also compared with OpenMesh's, because OpenMesh silently drops faces with a bad index and
// duplicates the vertices of a face it cannot add (non-manifold). PLY goes through OpenMesh only
// (float32 positions, uchar colours) with its header counts as the cross-check.
#include <string>

#include "mesh/types.hpp"

namespace mg::mesh {

struct ReadOptions {
  bool validate =
      true;  // run validate_mesh (mesh/validate.hpp): finite coordinates, ranges, no zero-area or non-manifold faces
};

// Returns V (#V by 3), F (#F by 3, 0-based) and, for a PLY with vertex colours, C (#V by 3); C is empty otherwise.
// Throws mg::Error naming the file and the first offending element (with its line for OBJ/OFF).
Mesh read_mesh(const std::string& path, const ReadOptions& opt = {});

// Writes m by the extension of path, atomically (AtomicFile). PLY: binary little-endian, with colours
// when m.C has #V rows. Throws mg::Error on an unknown extension or an inconsistent mesh.
void write_mesh(const std::string& path, const Mesh& m);

}  // namespace mg::mesh
