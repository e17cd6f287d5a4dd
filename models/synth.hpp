#pragma once
// `meshgrad synth`: a FaceWareHouse-layout dataset made from the embedded ICT face model.
//   DIR/Tester_{i}/Blendshape/shape_{j}.obj   i = 1..N, j = 0..E−1, shape_0 neutral, millimetres
//   DIR/meta.json                              recipes, seed, counts, source, units, arguments
// Identity i: neutral + Σ_k w_ik identity[k] over all K modes, w_ik ~ N(0, 1) (the modes are
// pre-scaled by their σ). Expression j ≥ 1: recipe j−1 (expression_recipes.hpp) on the generic
// face, carried to identity i by deformation transfer (one factorisation per identity).
// Deterministic: the same options (threads excepted) give byte-identical files.
#include <cstdint>
#include <string>

namespace mg::data {

// --vertices T: the decimated template has T vertices when the decimater can get there, never
// more than T · (1 + kVertexTolerance) (mesh/decimate.hpp decimate_to_target); else an error.
constexpr double kVertexTolerance = 0.05;

struct SynthOptions {
  std::string out;             // DIR (written as DIR.tmp-<pid>, renamed at the end)
  std::string model_dir;       // the ICT model folder; empty -> default_ict_dir()
  int identities = 20;         // N ≥ 1
  int expressions = 10;        // E ≥ 1 (shape_0 .. shape_{E−1})
  uint64_t seed = 1;
  int vertices = 0;            // 0: full resolution; else decimate the template once to T (see above)
  int threads = 0;             // 0: OpenMP's default
  bool quiet = false;
};

struct SynthResult {
  int identities = 0, expressions = 0, vertices = 0, faces = 0;
  double seconds = 0;
};

// Throws mg::UsageError for impossible options, mg::Error for I/O or geometry failures
// (DIR is then left untouched).
SynthResult synthesize(const SynthOptions& options);

}  // namespace mg::data
