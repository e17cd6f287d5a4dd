#pragma once
// Our own check of a PLY header, run before OpenMesh sees the file (mesh/io.cpp read_mesh).
// OpenMesh's PLY header parser loops forever on some damaged headers and reserves whatever a count
// says, so only a header that passes here is handed to it:
//   - "ply", one "format ascii|binary_little_endian|binary_big_endian 1.0", comments, "element NAME
//     COUNT" (COUNT a decimal integer in [0, 2^31-1], each name once), "property TYPE NAME" /
//     "property list COUNT_TYPE ITEM_TYPE NAME" with the PLY types, an exact "end_header" line, all
//     within the first 64 KiB, every line with exactly its tokens;
//   - element vertex with scalar x, y, z and element face with a list vertex_indices (or vertex_index);
//   - the data after the header can hold what the counts declare: binary, the exact scalar sizes plus
//     each list's length field (3 indices per face at least); ascii, 2 bytes per number at least.
#include <string>

namespace mg::mesh {

struct PlyCounts {
  long long vertices = 0, faces = 0;
};

// Throws mg::Error naming the file, the header line or element and what was expected.
PlyCounts check_ply_header(const std::string& path);

}  // namespace mg::mesh
