// meshgrad crossval: the folds of an expression split pooled into Table 2 (models/eval/crossval.hpp).
#include <cstdio>

#include "models/cli/args.hpp"
#include "models/eval/crossval.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_crossval {
namespace {

const char* kUsage =
    "usage: meshgrad crossval --fold EVAL_DIR [--fold EVAL_DIR ...] --out DIR [--protocol centroid|authors]\n"
    "                         [--quiet]\n"
    "Pools the folds of an expression split into the paper's Table 2 (expression extrapolation, §4.4):\n"
    "each EVAL_DIR is the --out of a meshgrad eval on a PREP made with prepare --test-expressions SEQ\n"
    "(one held-out sequence a fold; scripts/table2.sh makes all twelve). Per method, per fold and over\n"
    "every fold's meshes: the mean and median of each test mesh's mean vertex distance (mm; protocol\n"
    "centroid, the default, or authors), with 95% intervals from resampling subjects. Writes\n"
    "DIR/table2.json, DIR/table2.md and DIR/table2_folds.png (docs/evaluation.md, \"Table 2\").\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  mg::eval::CrossvalOptions o;
  o.folds = a.get_all("--fold");
  o.out = a.required("--out");
  o.protocol = a.get_choice("--protocol", "centroid", {"centroid", "authors"});
  o.quiet = a.flag("--quiet");
  a.finish();
  mg::eval::run_crossval(o);
  std::printf("%s/table2.md\n", o.out.c_str());
  return 0;
}

mg::cli::Command reg{"crossval", "pool the folds of an expression split into Table 2", run};

}  // namespace
}  // namespace cmd_crossval
