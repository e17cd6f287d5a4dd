#pragma once
// The embedded ICT-FaceKit face model (data/ict-face, see its README.md):
//   shape = neutral + Σ_k w_k · identity[k] + Σ_e b_e · expression[e]
// with w_k ~ N(0, 1) (the identity modes are pre-scaled by their standard deviation) and
// b_e ∈ [0, 1]. Units are those of the files: centimetres.
#include <string>
#include <vector>

#include "mesh/types.hpp"

namespace mg::data {

struct IctModel {
  mesh::Mesh neutral;                         // V = 9409 vertices, F = 18460 triangles (cm)
  std::vector<mesh::Vertices> identity;       // K (100) offsets, each #V by 3 (cm per unit weight)
  std::vector<mesh::Vertices> expression;     // E (53) blendshape offsets, each #V by 3 (cm at weight 1)
  std::vector<std::string> identity_names;    // K names (meta.json identity_names)
  std::vector<std::string> expression_names;  // E names (meta.json expression_names, ARKit style)
  std::string source;                         // meta.json "source" (provenance, for synth's meta.json)
  std::string dir;                            // the folder it was read from

  int expression_index(const std::string& name) const;  // throws mg::Error for an unknown name
};

// The default location: <source tree>/data/ict-face (MESHGRAD_ICT_DIR overrides, for installs).
std::string default_ict_dir();

// Reads DIR/neutral.obj, DIR/identity.npy (K, V, 3), DIR/expression.npy (E, V, 3) and
// DIR/meta.json, and checks them against each other: the offsets' V equals the mesh's vertex
// count, K and E equal the name lists' lengths, every value is finite. Each error names the file.
IctModel load_ict_model(const std::string& dir);

}  // namespace mg::data
