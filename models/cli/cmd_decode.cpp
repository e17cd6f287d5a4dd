// meshgrad decode: codes (JSON, as encode writes) -> a mesh through the decoders and the fusion net.
#include "autograd/base/json_file.hpp"
#include "models/cli/args.hpp"
#include "models/cli/model_io.hpp"
#include "models/infer/latent_ops.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_decode {
namespace {

const char* kUsage = "usage: meshgrad decode --run RUN --codes codes.json --out M.obj\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  const std::string run_dir = a.required("--run"), path = a.required("--codes"), out = a.required("--out");
  a.finish();
  const auto j = mg::read_json_file(path, "identity and expression codes as meshgrad encode writes them");
  auto m = mg::model::TrainedModel::open(run_dir);
  mg::cli::write_model_mesh(m, out, m.decode(mg::model::codes_from_json(j, path)));
  return 0;
}

mg::cli::Command reg{"decode", "identity and expression codes (JSON) -> mesh with a trained run", run};

}  // namespace
}  // namespace cmd_decode
