// meshgrad encode: a mesh -> its codes z_id, z_exp (the encoders' mu) as JSON.
#include "autograd/base/atomic_file.hpp"
#include "models/cli/args.hpp"
#include "models/cli/model_io.hpp"
#include "models/infer/latent_ops.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_encode {
namespace {

const char* kUsage = "usage: meshgrad encode --run RUN --mesh M.obj --out codes.json\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  const std::string run_dir = a.required("--run"), path = a.required("--mesh"), out = a.required("--out");
  a.finish();
  auto m = mg::model::TrainedModel::open(run_dir);
  auto j = mg::model::codes_to_json(m.encode(mg::cli::read_model_mesh(m, path)));
  j["mesh"] = path;
  mg::write_file_atomic(out, j.dump(2) + "\n");
  return 0;
}

mg::cli::Command reg{"encode", "mesh -> identity and expression codes (JSON) with a trained run", run};

}  // namespace
}  // namespace cmd_encode
