#include "models/synth.hpp"

#include <filesystem>

#include <nlohmann/json.hpp>

#include "autograd/atomic_file.hpp"
#include "autograd/error.hpp"
#include "autograd/progress.hpp"
#include "mesh/decimate.hpp"
#include "mesh/deformation_transfer.hpp"
#include "mesh/io.hpp"
#include "models/data_rng.hpp"
#include "models/expression_recipes.hpp"
#include "models/ict_model.hpp"
#include "models/parallel_items.hpp"
#include "models/staging_dir.hpp"

namespace mg::data {

namespace {

constexpr double kMillimetresPerCentimetre = 10.0;

// The ICT model at synthesis resolution, in millimetres: every array restricted to the kept
// vertices of the decimated template (offsets are per vertex, so restriction is exact).
void to_synthesis_resolution(IctModel& m, int target_vertices, nlohmann::json& decimation_info) {
  auto scale = [](mesh::Vertices& v) { v *= kMillimetresPerCentimetre; };
  scale(m.neutral.V);
  for (auto& d : m.identity) scale(d);
  for (auto& d : m.expression) scale(d);
  decimation_info = {{"requested_vertices", target_vertices}, {"full_vertices", m.neutral.V.rows()}};
  if (target_vertices <= 0 || target_vertices >= m.neutral.V.rows()) return;
  auto dec = mesh::decimate_to_target(m.neutral.V, m.neutral.F, target_vertices, kVertexTolerance);
  m.neutral.V = mesh::apply_decimation(m.neutral.V, dec);
  m.neutral.F = dec.F;
  for (auto& d : m.identity) d = mesh::apply_decimation(d, dec);
  for (auto& d : m.expression) d = mesh::apply_decimation(d, dec);
  decimation_info["kept_vertices"] = dec.kept.size();
}

std::string identity_dir(const std::string& root, int i) { return root + "/Tester_" + std::to_string(i + 1) + "/Blendshape"; }

}  // namespace

SynthResult synthesize(const SynthOptions& o) {
  if (o.out.empty()) throw UsageError("synth: --out is required");
  if (o.identities < 1) throw UsageError(msg("synth: --identities must be ≥ 1, got ", o.identities));
  if (o.expressions < 1) throw UsageError(msg("synth: --expressions must be ≥ 1, got ", o.expressions));
  if (o.vertices < 0 || (o.vertices > 0 && o.vertices < 100))
    throw UsageError(msg("synth: --vertices must be 0 (full) or ≥ 100, got ", o.vertices));
  if (o.threads < 0) throw UsageError(msg("synth: --threads must be ≥ 0, got ", o.threads));

  Progress progress("synth", o.quiet);
  IctModel model = load_ict_model(o.model_dir.empty() ? default_ict_dir() : o.model_dir);
  nlohmann::json decimation;
  to_synthesis_resolution(model, o.vertices, decimation);
  const mesh::Faces& F = model.neutral.F;
  const mesh::Vertices& generic = model.neutral.V;
  auto recipes = make_recipes(model, o.expressions - 1, o.seed);

  // Source side of every transfer, shared by all identities: generic neutral -> generic expression.
  std::vector<mesh::SourceGradients> sources;
  for (auto& r : recipes) sources.push_back(mesh::source_gradients(generic, generic + recipe_offset(model, r), F));

  const int N = o.identities, K = int(model.identity.size());
  std::vector<std::vector<double>> weights(static_cast<size_t>(N), std::vector<double>(static_cast<size_t>(K)));
  for (int i = 0; i < N; ++i) {
    auto rng = DataRng::stream(o.seed, Stream::SynthIdentity, uint64_t(i));
    for (auto& w : weights[size_t(i)]) w = rng.normal();
  }

  StagingDir out(o.out, "meta.json");
  for_each_item(N, o.threads, progress, "identity", [&](int i) {
    mesh::Mesh m{generic, F, {}};
    for (int k = 0; k < K; ++k) m.V += weights[size_t(i)][size_t(k)] * model.identity[size_t(k)];
    std::string dir = identity_dir(out.path(), i);
    std::filesystem::create_directories(dir);
    mesh::write_mesh(dir + "/shape_0.obj", m);
    if (sources.empty()) return;
    mesh::DeformationTransfer dt(m.V, F);  // factor once per identity, reuse for every expression
    for (size_t j = 0; j < sources.size(); ++j)
      mesh::write_mesh(dir + "/shape_" + std::to_string(j + 1) + ".obj", mesh::Mesh{dt.transfer(sources[j]), F, {}});
  });

  nlohmann::json meta;
  meta["generator"] = "meshgrad synth";
  meta["layout"] = "fwh";
  meta["units"] = "mm";
  meta["source"] = {{"model", "ICT-FaceKit face area (data/ict-face)"},
                    {"model_units", "cm"},
                    {"scale_to_output", kMillimetresPerCentimetre},
                    {"ict_source", model.source.empty() ? nlohmann::json() : nlohmann::json::parse(model.source)}};
  meta["seed"] = o.seed;
  meta["counts"] = {{"identities", N}, {"expressions", o.expressions}, {"vertices", generic.rows()}, {"faces", F.rows()},
                    {"identity_modes", K}};
  // Threads and --quiet are left out on purpose: they must not change a byte of the output.
  meta["arguments"] = {{"identities", N}, {"expressions", o.expressions}, {"seed", o.seed}, {"vertices", o.vertices}};
  meta["decimation"] = decimation;
  meta["identity_weights"] = {{"distribution", "N(0, 1) per mode, all modes"}, {"rng", "mg::ag::Rng(seed).split(1).split(i), Box-Muller normals"}};
  nlohmann::json rj = nlohmann::json::array();
  rj.push_back({{"file", "shape_0.obj"}, {"name", "neutral"}, {"blendshapes", nlohmann::json::array()}});
  for (size_t j = 0; j < recipes.size(); ++j) {
    nlohmann::json shapes = nlohmann::json::array();
    for (auto& s : recipes[j].shapes) shapes.push_back({{"name", s.name}, {"weight", s.weight}});
    rj.push_back({{"file", "shape_" + std::to_string(j + 1) + ".obj"}, {"name", recipes[j].name}, {"blendshapes", shapes}});
  }
  meta["expressions"] = rj;
  meta["transfer"] = "deformation transfer (Sumner & Popovic 2004) of generic neutral -> generic + sum b_e expression[e] onto each identity's neutral";
  write_file_atomic(out.file("meta.json"), meta.dump(1) + "\n");
  out.commit();
  progress.finish_line(msg(N, " identities x ", o.expressions, " expressions, ", generic.rows(), " vertices -> ", o.out));
  return {N, o.expressions, int(generic.rows()), int(F.rows()), progress.seconds()};
}

}  // namespace mg::data
