// meshgrad interpolate: identity and expression codes interpolated separately (paper §5.2, Fig. 4).
#include <cstdio>
#include <filesystem>

#include "autograd/base/atomic_file.hpp"
#include "models/cli/args.hpp"
#include "models/cli/model_io.hpp"
#include "models/infer/latent_ops.hpp"

// A namespace of its own: the CLI is compiled as one unity file (models/CMakeLists.txt).
namespace cmd_interpolate {
namespace {

const char* kUsage =
    "usage: meshgrad interpolate --run RUN --a A.obj --b B.obj --out DIR [--steps 0.25]\n"
    "Writes DIR/id{i}_exp{j}.obj for z_id = lerp(A, B, t_i), z_exp = lerp(A, B, t_j), t in 0, step, .., 1,\n"
    "and DIR/index.json listing every cell.\n";

int run(int argc, char** argv) {
  mg::cli::Args a(argc, argv, kUsage);
  if (a.help()) return 0;
  const std::string run_dir = a.required("--run"), pa = a.required("--a"), pb = a.required("--b"),
                    out = a.required("--out");
  const double step = a.get_double("--steps", 0.25);
  a.finish();
  mg::model::interpolation_steps(step);  // a usage error before any work
  auto m = mg::model::TrainedModel::open(run_dir);
  auto A = mg::cli::read_model_mesh(m, pa), B = mg::cli::read_model_mesh(m, pb);
  auto cells = mg::model::interpolate(m, A, B, step);
  std::filesystem::create_directories(out);
  nlohmann::json index = {{"run", run_dir}, {"a", pa}, {"b", pb}, {"step", step}, {"cells", nlohmann::json::array()}};
  for (auto& c : cells) {
    const std::string name = mg::msg("id", c.i, "_exp", c.j, ".obj");
    mg::cli::write_model_mesh(m, out + "/" + name, c.V);
    index["cells"].push_back({{"file", name}, {"i", c.i}, {"j", c.j}, {"t_id", c.t_id}, {"t_exp", c.t_exp}});
  }
  mg::write_file_atomic(out + "/index.json", index.dump(2) + "\n");
  return 0;
}

mg::cli::Command reg{"interpolate", "grid of meshes between two faces, identity and expression separately", run};

}  // namespace
}  // namespace cmd_interpolate
