// meshgrad prepare: a dataset folder -> PREP (DR features, split, targets, augmentation, statistics).
#include <cstdio>
#include <sstream>

#include "autograd/base/error.hpp"
#include "models/cli/args.hpp"
#include "models/data/prepare.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_prepare {
namespace {

const char* kUsage =
    "usage: meshgrad prepare --data DIR --layout fwh|coma --out PREP [--test-identities K] [--augment N]\n"
    "                        [--augment-m M] [--augment-signs positive|random] [--vertices T] [--seed S]\n"
    "                        [--threads T] [--quiet]\n"
    "                        [--coma-neutral SUBJECT=SEQUENCE/FRAME ...] [--coma-frame-step S]\n"
    "                        [--test-expressions SEQ[,SEQ..]]\n"
    "Reads every mesh (one topology), splits identities (the last 10 %, at least 2, are test), builds\n"
    "the reference (mean training neutral), the triplets (M, M_id, M_exp), the DR of every mesh, the\n"
    "augmented identities and the normalisation statistics (training split only), and writes PREP\n"
    "(manifest.json + .npy arrays; docs/data.md). Nothing is written under PREP if a step fails.\n"
    "  --layout fwh   ROOT/Tester_i/Blendshape/shape_j.obj      --layout coma  ROOT/subject/sequence/frame.ply\n"
    "  --test-identities K   the last K identities are test     --augment N    augmented identities (default 0)\n"
    "  --augment-m M  training identities per augmented identity (default 5, paper 3.4; at most all)\n"
    "  --augment-signs positive|random   positive: every coefficient >= 0 (paper 3.4, default); random: a\n"
    "                 random sign per coefficient, so augmented identities fill the training span\n"
    "  --vertices T   decimate the first mesh to <= T vertices and apply the same subset to all\n"
    "  --seed S       augmentation draws (default 1)            --threads T    OpenMP threads\n"
    "  --coma-neutral S=Q/F  subject S's identity mesh (default: first frame of its first sequence)\n"
    "  --test-expressions SEQ,..  coma: these sequences of every subject are the test meshes and every\n"
    "                 subject trains on the others (Table 2's folds; instead of --test-identities)\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  mg::data::PrepareOptions o;
  for (int i = 1; i < argc; ++i) o.command_line.push_back(argv[i]);
  o.data = a.required("--data");
  o.layout = a.required_choice("--layout", {"fwh", "coma"});
  o.out = a.required("--out");
  o.test_identities = a.get_int32("--test-identities", -1, 1);  // -1: the layout's default split
  o.augment = a.get_int32("--augment", 0);
  o.augment_m = a.get_int32("--augment-m", 5, 1);
  o.augment_signed = a.get_choice("--augment-signs", "positive", {"positive", "random"}) == "random";
  o.vertices = a.get_int32("--vertices", 0);
  o.seed = a.get_seed("--seed", 1);
  o.threads = a.get_int32("--threads", 0);
  o.quiet = a.flag("--quiet");
  for (auto& v : a.get_all("--coma-neutral")) {
    auto eq = v.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == v.size())
      throw mg::UsageError(
          mg::msg("meshgrad prepare: --coma-neutral expects SUBJECT=SEQUENCE/FRAME, got '", mg::printable(v), "'"));
    o.coma_neutral[v.substr(0, eq)] = v.substr(eq + 1);
  }
  o.coma_frame_step = a.get_int32("--coma-frame-step", 1);
  for (const std::string& list : a.get_all("--test-expressions")) {
    std::stringstream ss(list);
    std::string item;
    while (std::getline(ss, item, ','))
      if (!item.empty()) o.test_expressions.push_back(item);
    if (o.test_expressions.empty()) throw mg::UsageError("meshgrad prepare: --test-expressions expects SEQ[,SEQ..]");
  }
  a.finish();
  auto r = mg::data::prepare(o);
  if (!o.quiet)
    std::printf("prepared %d meshes of %d identities (%d train, %d test), %d vertices, %d augmented -> %s in %.1fs\n",
                r.meshes, r.identities, r.train_identities, r.test_identities, r.vertices, r.augmented, o.out.c_str(),
                r.seconds);
  return 0;
}

mg::cli::Command reg{"prepare", "turn a fwh/coma dataset into DR features, split, targets and statistics", run};

}  // namespace
}  // namespace cmd_prepare
