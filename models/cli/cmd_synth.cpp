// meshgrad synth: the embedded ICT face model -> a FaceWareHouse-layout dataset, or COMA-style
// expression sequences (--layout coma) (models/data/synth.hpp).
#include <cstdio>

#include "autograd/base/error.hpp"
#include "models/cli/args.hpp"
#include "models/data/synth.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_synth {
namespace {

const char* kUsage =
    "usage: meshgrad synth --out DIR [--layout fwh|coma] [--identities N] [--expressions E] [--seed S]\n"
    "                      [--vertices T] [--identity-modes K] [--intensity-jitter J] [--jaw-hinge DEG]\n"
    "                      [--identity-space positions|dr] [--frames F] [--frame-jitter X]\n"
    "                      [--model ICT_DIR] [--threads T] [--quiet]\n"
    "Writes DIR/Tester_{i}/Blendshape/shape_{j}.obj (i = 1..N, j = 0..E-1, shape_0 neutral) in\n"
    "millimetres, DIR/meta.json and DIR/front_face.txt (the vertices in front of the ears, without\n"
    "neck and scalp: 0-based, ascending, one per line). Identities are random ICT identities\n"
    "(w ~ N(0,1) per mode); shape_j, j >= 1, is a fixed blendshape recipe transferred to each\n"
    "identity (docs/data.md), varied per performer as below.\n"
    "  --identities N   default 20      --expressions E  default 10 (including the neutral)\n"
    "  --seed S         default 1       --vertices T     decimate the template once to T vertices\n"
    "                   (T >= 100; exactly T when reachable, at most 5 % more, else an error)\n"
    "Performer variation (makes the data not bilinear; --intensity-jitter 0 --jaw-hinge 0 gives\n"
    "the recipe-only data, every performer the same intensity and only the blendshape's jaw):\n"
    "  --identity-modes K    default 100   identities use the first K of the 100 ICT identity modes\n"
    "  --intensity-jitter J  default 0.3   J in [0, 1): identity i does expression j with intensity\n"
    "                        f_ij ~ U(1-J, 1+J), scaling every blendshape weight of the recipe (and\n"
    "                        the jaw angle); recorded in meta.json\n"
    "  --jaw-hinge DEG       default 15    DEG in [0, 60]: for recipes with jawOpen weight w the jaw\n"
    "                        region also turns by f_ij * w * DEG degrees about the identity's own\n"
    "                        left-right hinge axis in front of the ears (chin and lower lip rigidly,\n"
    "                        smooth falloff to the cheeks); 0 = off\n"
    "  --identity-space positions|dr  default positions: identity = neutral + sum_k w_k mode_k; dr: the\n"
    "                        same modes and weights summed in DR coordinates and decoded, so the\n"
    "                        identities are linear in DR instead of positions (a control; docs/data.md)\n"
    "--layout coma: COMA-style sequences instead, DIR/{subject}/{sequence}/{sequence}.{t:06}.ply\n"
    "  (t = 1..F): N subjects (COMA's folder names) x E of COMA's 12 sequences (bareteeth ..\n"
    "  mouth_up, as ICT blendshapes), each from the neutral to the expression's apex at the middle\n"
    "  frame and back (a raised cosine times the performer intensity), read by prepare --layout coma\n"
    "  --identities N   default 12 with coma   --expressions E  default 12 with coma (1..12)\n"
    "  --frames F       default 24 (F >= 3)    frames per sequence\n"
    "  --frame-jitter X default 0.03 (0..0.2)  per-frame relative jitter of the intensity and of each\n"
    "                   blendshape weight, tapering to 0 at the apex\n"
    "  --model DIR      the ICT model folder (default: data/ict-face next to the binary's source tree)\n"
    "  --threads T      OpenMP threads (does not change the output)\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  mg::data::SynthOptions o;
  o.out = a.required("--out");
  o.layout = a.get_choice("--layout", o.layout, {"fwh", "coma"});
  const bool coma = o.layout == "coma";
  if (!coma && (a.has("--frames") || a.has("--frame-jitter")))
    throw mg::UsageError("meshgrad synth: --frames and --frame-jitter are for --layout coma");
  o.identities = a.get_int32("--identities", coma ? 12 : o.identities);  // COMA: 12 subjects x 12 sequences
  o.expressions = a.get_int32("--expressions", coma ? 12 : o.expressions);
  o.frames = a.get_int32("--frames", o.frames);
  o.frame_jitter = a.get_double("--frame-jitter", o.frame_jitter);
  o.seed = a.get_seed("--seed", 1);
  o.vertices = a.get_int32("--vertices", 0);
  o.identity_modes = a.get_int32("--identity-modes", o.identity_modes);
  o.intensity_jitter = a.get_double("--intensity-jitter", o.intensity_jitter);
  o.jaw_hinge_deg = a.get_double("--jaw-hinge", o.jaw_hinge_deg);
  o.identity_space = a.get_choice("--identity-space", o.identity_space, {"positions", "dr"});
  o.model_dir = a.get("--model", "");
  o.threads = a.get_int32("--threads", 0);
  o.quiet = a.flag("--quiet");
  a.finish();
  auto r = mg::data::synthesize(o);
  if (!o.quiet && coma)
    std::printf("wrote %d subjects x %d sequences x %d frames (%d vertices, %d faces) to %s in %.1fs\n", r.identities,
                r.expressions, r.frames, r.vertices, r.faces, o.out.c_str(), r.seconds);
  else if (!o.quiet)
    std::printf("wrote %d identities x %d expressions (%d vertices, %d faces) to %s in %.1fs\n", r.identities,
                r.expressions, r.vertices, r.faces, o.out.c_str(), r.seconds);
  return 0;
}

mg::cli::Command reg{"synth", "write a FaceWareHouse-layout dataset (or COMA-style sequences) from the ICT face model",
                     run};

}  // namespace
}  // namespace cmd_synth
