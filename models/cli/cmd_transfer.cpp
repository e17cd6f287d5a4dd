// meshgrad transfer: the expression of A onto the identity of B (paper §5.1, models/infer/latent_ops.hpp).
#include <cstdio>

#include "models/cli/args.hpp"
#include "models/cli/model_io.hpp"
#include "models/infer/latent_ops.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_transfer {
namespace {

const char* kUsage = "usage: meshgrad transfer --run RUN --source A.obj --target B.obj --out C.obj\n"
                     "Encodes A and B, decodes A's expression code z_exp with B's identity code z_id through the\n"
                     "fusion network and DR decode. A and B must have the run's reference topology.\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  const std::string run_dir = a.required("--run"), src = a.required("--source"), dst = a.required("--target"),
                    out = a.required("--out");
  a.finish();
  auto m = mg::model::TrainedModel::open(run_dir);
  auto A = mg::cli::read_model_mesh(m, src), B = mg::cli::read_model_mesh(m, dst);
  mg::cli::write_model_mesh(m, out, mg::model::transfer_expression(m, A, B));
  return 0;
}

mg::cli::Command reg{"transfer", "expression of one mesh onto the identity of another (trained run)", run};

}  // namespace
}  // namespace cmd_transfer
