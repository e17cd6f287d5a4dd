#pragma once
// `meshgrad synth`: a FaceWareHouse-layout dataset made from the embedded ICT face model.
//   DIR/Tester_{i}/Blendshape/shape_{j}.obj   i = 1..N, j = 0..E−1, shape_0 neutral, millimetres
//   (layout "coma": DIR/{subject}/{sequence}/{sequence}.{t:06}.ply instead, COMA-style sequences
//   from neutral to the expression's apex and back: synth_coma.cpp, docs/data.md)
//   DIR/meta.json                              recipes, seed, counts, source, units, arguments,
//                                              per-(identity, expression) intensity and jaw angle
//   DIR/front_face.txt                         the front-face vertices (0-based, ascending, one a line)
// Identity i: neutral + Σ_{k<K} w_ik identity[k], w_ik ~ N(0, 1) (the modes are pre-scaled by
// their σ), or the same sum taken in DR coordinates (identity_space "dr"). Expression j ≥ 1:
// recipe j−1 (expression_recipes.hpp) with every weight times the performer's intensity f_ij on
// the generic face, carried to identity i by deformation transfer
// (one factorisation per identity); then, for recipes with jawOpen weight w, the jaw region turns
// by f_ij · w · jaw_hinge_deg about identity i's own hinge (models/data/face_regions.hpp).
// Deterministic: the same options (threads excepted) give byte-identical files.
#include <cstdint>
#include <string>
#include <vector>

#include "mesh/types.hpp"
#include "models/data/face_regions.hpp"
#include "models/data/ict_model.hpp"

namespace mg::data {

// --vertices T: the decimated template has T vertices when the decimater can get there, never
// more than T · (1 + kVertexTolerance) (mesh/decimate.hpp decimate_to_target); else an error.
constexpr double kVertexTolerance = 0.05;
// --jaw-hinge DEG is at most this (a jaw opens about 30-40 degrees at most; beyond 60 the mesh folds).
constexpr double kMaxJawHingeDeg = 60.0;

struct SynthOptions {
  std::string out;        // DIR (written as DIR.tmp-<pid>, renamed at the end)
  std::string model_dir;  // the ICT model folder; empty -> default_ict_dir()
  int identities = 20;    // N ≥ 1
  int expressions = 10;   // E ≥ 1 (shape_0 .. shape_{E−1})
  uint64_t seed = 1;
  int vertices = 0;  // 0: full resolution; else decimate the template once to T (see above)
  int threads = 0;   // 0: OpenMP's default
  bool quiet = false;
  // Performer variation (docs/data.md). intensity_jitter 0 and jaw_hinge_deg 0 give the
  // recipe-only data (every performer the same intensity, the jaw only the blendshape's).
  int identity_modes = 100;       // K ∈ [1, 100]: identities use the first K ICT identity modes
  double intensity_jitter = 0.3;  // J ∈ [0, 1): f_ij ~ U(1 − J, 1 + J) per (identity, expression)
  double jaw_hinge_deg = 15.0;    // DEG ∈ [0, 60]: jaw rotation at jawOpen weight 1 and f = 1 (0: off)
  // Where the identity weights combine the modes (docs/data.md, "Identity space"): "positions",
  // neutral + Σ w_ik identity[k]; "dr", the DR decode of Σ w_ik DR(neutral + identity[k]) relative to
  // the neutral, the same modes and weights made linear in DR coordinates instead (a control).
  std::string identity_space = "positions";
  // "fwh" (above) or "coma": identities are subjects, expressions are sequences of `frames` frames
  // whose intensity follows a raised cosine to the apex and back, varied per frame by up to
  // frame_jitter (relative; docs/data.md, "COMA-style sequences").
  std::string layout = "fwh";
  int frames = 24;             // T ≥ 3 frames per sequence (coma)
  double frame_jitter = 0.03;  // in [0, kMaxFrameJitter] (coma)
};
constexpr double kMaxFrameJitter = 0.2;

// The model and face regions at synthesis resolution, in millimetres (what synthesize() uses):
// every per-vertex array restricted to the kept vertices of the decimated template.
struct SynthesisGeometry {
  IctModel model;               // mm, at synthesis resolution
  std::vector<int> kept;        // full-resolution index of each vertex (0..V−1 when not decimated)
  FaceLandmarks landmarks;      // found at full resolution (positions in mm)
  JawHinge hinge;               // weight restricted to the kept vertices
  std::vector<int> front_face;  // at synthesis resolution, ascending
  int full_vertices = 0;
  int full_front_face = 0;  // the mask's size at full resolution
};
SynthesisGeometry synthesis_geometry(const std::string& model_dir, int target_vertices);

struct SynthResult {
  int identities = 0, expressions = 0, vertices = 0, faces = 0;
  double seconds = 0;
  int frames = 0;  // per sequence (coma); 0 for fwh
};

// Throws mg::UsageError for impossible options, mg::Error for I/O or geometry failures
// (DIR is then left untouched).
SynthResult synthesize(const SynthOptions& options);

}  // namespace mg::data
