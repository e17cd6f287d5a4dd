// meshgrad decode: codes (JSON, as encode writes) -> a mesh through the decoders and the fusion net.
#include <fstream>
#include <sstream>

#include "models/cli/args.hpp"
#include "models/cli/model_io.hpp"
#include "models/infer/latent_ops.hpp"

namespace {

const char* kUsage = "usage: meshgrad decode --run RUN --codes codes.json --out M.obj\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  const std::string run_dir = a.required("--run"), path = a.required("--codes"), out = a.required("--out");
  a.finish();
  std::ifstream in(path);
  if (!in) throw mg::Error(mg::msg(path, ": cannot open"));
  std::stringstream ss;
  ss << in.rdbuf();
  auto j = nlohmann::json::parse(ss.str(), nullptr, false);
  if (j.is_discarded()) throw mg::Error(mg::msg(path, ": not valid JSON"));
  auto m = mg::model::TrainedModel::open(run_dir);
  mg::cli::write_model_mesh(m, out, m.decode(mg::model::codes_from_json(j, path)));
  return 0;
}

mg::cli::Command reg{"decode", "identity and expression codes (JSON) -> mesh with a trained run", run};

}  // namespace
