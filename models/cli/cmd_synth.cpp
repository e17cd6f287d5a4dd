// meshgrad synth: the embedded ICT face model -> a FaceWareHouse-layout dataset (models/data/synth.hpp).
#include <cstdio>

#include "autograd/base/error.hpp"
#include "models/cli/args.hpp"
#include "models/data/synth.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_synth {
namespace {

const char* kUsage =
    "usage: meshgrad synth --out DIR [--identities N] [--expressions E] [--seed S] [--vertices T]\n"
    "                      [--identity-modes K] [--intensity-jitter J] [--jaw-hinge DEG]\n"
    "                      [--identity-space positions|dr]\n"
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
    "  --model DIR      the ICT model folder (default: data/ict-face next to the binary's source tree)\n"
    "  --threads T      OpenMP threads (does not change the output)\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  mg::data::SynthOptions o;
  o.out = a.required("--out");
  o.identities = a.get_int32("--identities", o.identities);
  o.expressions = a.get_int32("--expressions", o.expressions);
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
  if (!o.quiet)
    std::printf("wrote %d identities x %d expressions (%d vertices, %d faces) to %s in %.1fs\n", r.identities,
                r.expressions, r.vertices, r.faces, o.out.c_str(), r.seconds);
  return 0;
}

mg::cli::Command reg{"synth", "write a FaceWareHouse-layout dataset from the embedded ICT face model", run};

}  // namespace
}  // namespace cmd_synth
