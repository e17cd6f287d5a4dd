#include "models/data/synth.hpp"

#include <cmath>
#include <filesystem>
#include <memory>

#include <nlohmann/json.hpp>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/progress.hpp"
#include "mesh/decimate.hpp"
#include "mesh/deformation_transfer.hpp"
#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"
#include "mesh/io.hpp"
#include "models/data/data_rng.hpp"
#include "models/data/expression_recipes.hpp"
#include "models/data/ict_model.hpp"
#include "models/data/parallel_items.hpp"
#include "models/data/staging_dir.hpp"
#include "models/data/synth_run.hpp"

namespace mg::data {

namespace {

// The ICT model in millimetres, full resolution.
void to_millimetres(IctModel& m) {
  auto scale = [](mesh::Vertices& v) { v *= kMillimetresPerCentimetre; };
  scale(m.neutral.V);
  for (auto& d : m.identity) scale(d);
  for (auto& d : m.expression) scale(d);
}

// Every array restricted to the kept vertices of the decimated template (offsets are per vertex,
// so restriction is exact). Returns the kept list (0..V−1 when nothing is decimated).
std::vector<int> to_synthesis_resolution(IctModel& m, int target_vertices, nlohmann::json& decimation_info) {
  decimation_info = {{"requested_vertices", target_vertices}, {"full_vertices", m.neutral.V.rows()}};
  std::vector<int> all(static_cast<size_t>(m.neutral.V.rows()));
  for (size_t v = 0; v < all.size(); ++v) all[v] = int(v);
  if (target_vertices <= 0 || target_vertices >= m.neutral.V.rows()) return all;
  auto dec = mesh::decimate_to_target(m.neutral.V, m.neutral.F, target_vertices, kVertexTolerance);
  m.neutral.V = mesh::apply_decimation(m.neutral.V, dec);
  m.neutral.F = dec.F;
  for (auto& d : m.identity) d = mesh::apply_decimation(d, dec);
  for (auto& d : m.expression) d = mesh::apply_decimation(d, dec);
  decimation_info["kept_vertices"] = dec.kept.size();
  return dec.kept;
}

// Full-resolution vertex masks / weights mapped to the kept vertices.
std::vector<int> restrict_mask(const std::vector<int>& full_mask, const std::vector<int>& kept, int full_vertices) {
  std::vector<char> in(static_cast<size_t>(full_vertices), 0);
  for (int v : full_mask) in[size_t(v)] = 1;
  std::vector<int> out;
  for (size_t t = 0; t < kept.size(); ++t)
    if (in[size_t(kept[t])]) out.push_back(int(t));
  return out;
}

std::string identity_dir(const std::string& root, int i) {
  return root + "/Tester_" + std::to_string(i + 1) + "/Blendshape";
}

constexpr double kPi = 3.14159265358979323846;

nlohmann::json geometry_meta(const SynthesisGeometry& g) {
  auto v3 = [](const Eigen::Vector3d& p) { return nlohmann::json::array({p.x(), p.y(), p.z()}); };
  return {{"eye_left_mm", v3(g.landmarks.eye_left)}, {"eye_right_mm", v3(g.landmarks.eye_right)},
          {"mouth_mm", v3(g.landmarks.mouth)},       {"nose_tip_mm", v3(g.landmarks.nose_tip)},
          {"eye_mouth_mm", g.landmarks.eye_mouth},   {"ear_vertices_full_resolution", g.landmarks.ears.size()},
          {"generic_hinge_mm", v3(g.hinge.point)}};
}

SynthesisGeometry build_geometry(const std::string& model_dir, int target_vertices, nlohmann::json& decimation) {
  SynthesisGeometry g;
  g.model = load_ict_model(model_dir.empty() ? default_ict_dir() : model_dir);
  to_millimetres(g.model);
  g.full_vertices = int(g.model.neutral.V.rows());
  // Regions are found once on the full-resolution generic face, then restricted like every array.
  g.landmarks = find_face_landmarks(g.model.neutral);
  g.hinge = find_jaw_hinge(g.model, g.landmarks);
  std::vector<int> front_full = front_face_vertices(g.model.neutral.V, g.landmarks);
  g.full_front_face = int(front_full.size());
  g.kept = to_synthesis_resolution(g.model, target_vertices, decimation);
  Eigen::VectorXd w(Eigen::Index(g.kept.size()));
  for (size_t t = 0; t < g.kept.size(); ++t) w[Eigen::Index(t)] = g.hinge.weight[g.kept[t]];
  g.hinge.weight = w;
  g.front_face = restrict_mask(front_full, g.kept, g.full_vertices);
  return g;
}

}  // namespace

SynthesisGeometry synthesis_geometry(const std::string& model_dir, int target_vertices) {
  nlohmann::json decimation;
  return build_geometry(model_dir, target_vertices, decimation);
}

void check_synth_options(const SynthOptions& o) {
  if (o.out.empty()) throw UsageError("synth: --out is required");
  if (o.identities < 1) throw UsageError(msg("synth: --identities must be ≥ 1, got ", o.identities));
  if (o.expressions < 1) throw UsageError(msg("synth: --expressions must be ≥ 1, got ", o.expressions));
  if (o.vertices < 0 || (o.vertices > 0 && o.vertices < 100))
    throw UsageError(msg("synth: --vertices must be 0 (full) or ≥ 100, got ", o.vertices));
  if (o.threads < 0) throw UsageError(msg("synth: --threads must be ≥ 0, got ", o.threads));

  if (o.identity_modes < 1 || o.identity_modes > 100)
    throw UsageError(msg("synth: --identity-modes must be in 1..100 (ICT identity modes), got ", o.identity_modes));
  if (!(o.intensity_jitter >= 0.0 && o.intensity_jitter < 1.0))
    throw UsageError(msg("synth: --intensity-jitter must be in [0, 1), got ", o.intensity_jitter));
  if (!(o.jaw_hinge_deg >= 0.0 && o.jaw_hinge_deg <= kMaxJawHingeDeg))
    throw UsageError(msg("synth: --jaw-hinge must be in [0, ", kMaxJawHingeDeg, "] degrees, got ", o.jaw_hinge_deg));
  if (o.identity_space != "positions" && o.identity_space != "dr")
    throw UsageError(msg("synth: --identity-space must be positions or dr, got '", o.identity_space, "'"));
  if (o.layout != "fwh" && o.layout != "coma")
    throw UsageError(msg("synth: --layout must be fwh or coma, got '", o.layout, "'"));
}

SynthRun start_synth_run(const SynthOptions& o) {
  SynthRun run;
  run.geo = build_geometry(o.model_dir, o.vertices, run.decimation);
  const IctModel& model = run.geo.model;
  if (o.identity_modes > int(model.identity.size()))
    throw UsageError(msg("synth: --identity-modes ", o.identity_modes, " but the model has ", model.identity.size(),
                         " identity modes"));
  const int N = o.identities, K = run.modes = o.identity_modes;
  // All 100 normals are drawn whatever K, so identity i's first K weights do not depend on K.
  const int K_all = int(model.identity.size());
  run.weights.assign(static_cast<size_t>(N), std::vector<double>(static_cast<size_t>(K_all)));
  run.hinges.assign(static_cast<size_t>(N), run.geo.hinge.point);
  for (int i = 0; i < N; ++i) {
    auto rng = DataRng::stream(o.seed, Stream::SynthIdentity, uint64_t(i));
    for (auto& w : run.weights[size_t(i)]) w = rng.normal();
    for (int k = 0; k < K; ++k)
      run.hinges[size_t(i)] += run.weights[size_t(i)][size_t(k)] * run.geo.hinge.mode_shift[size_t(k)];
  }
  // identity_space "dr": each mode's DR relative to the generic neutral; identity i is the decode
  // of their weighted sum, so its DR (not its positions) is linear in the weights.
  if (o.identity_space == "dr") {
    const mesh::Vertices& generic = model.neutral.V;
    const mesh::DrReference ref = mesh::make_dr_reference(generic, model.neutral.F);
    run.dr_decoder = std::make_unique<mesh::DrDecoder>(ref);  // keeps its own copy of the reference
    for (int k = 0; k < K; ++k) run.mode_dr.push_back(mesh::dr_encode(ref, generic + model.identity[size_t(k)]));
  }
  return run;
}

mesh::Vertices SynthRun::neutral(int i) const {
  const mesh::Vertices& generic = geo.model.neutral.V;
  const auto& w = weights[size_t(i)];
  if (dr_decoder) {
    mesh::Features g = mesh::Features::Zero(generic.rows(), mesh::kDrDims);
    for (int k = 0; k < modes; ++k) g += w[size_t(k)] * mode_dr[size_t(k)];
    mesh::Vertices V = dr_decoder->decode(g);
    if (!V.allFinite()) throw Error(msg("synth: identity ", i + 1, " decoded from DR to non-finite positions"));
    return V;
  }
  mesh::Vertices V = generic;
  for (int k = 0; k < modes; ++k) V += w[size_t(k)] * geo.model.identity[size_t(k)];
  return V;
}

mesh::Vertices SynthRun::perform(const mesh::DeformationTransfer& dt, int i, const mesh::SourceGradients& src,
                                 double jaw_deg) const {
  mesh::Vertices V = dt.transfer(src);
  // The jaw turns about this identity's own hinge, after the transfer (docs/data.md says why).
  if (jaw_deg > 0.0) V = rotate_jaw(V, hinges[size_t(i)], geo.hinge.weight, jaw_deg * kPi / 180.0);
  return V;
}

PerformerVariation performer_variation(const SynthOptions& o, const std::vector<ExpressionRecipe>& recipes) {
  PerformerVariation p;
  for (int i = 0; i < o.identities; ++i) {
    std::vector<double> f, a;
    for (size_t r = 0; r < recipes.size(); ++r) {
      double fij = 1.0;
      if (o.intensity_jitter > 0.0) {
        auto rng = DataRng::stream(o.seed, Stream::SynthIntensity, uint64_t(i), uint64_t(r + 1));
        fij = std::round(rng.uniform(1.0 - o.intensity_jitter, 1.0 + o.intensity_jitter) * 1e6) / 1e6;
      }
      double jaw = 0.0;
      for (auto& s : recipes[r].shapes)
        if (s.name == "jawOpen") jaw = fij * s.weight * o.jaw_hinge_deg;
      f.push_back(fij);
      a.push_back(jaw);
    }
    p.factor.push_back(std::move(f));
    p.jaw_deg.push_back(std::move(a));
  }
  return p;
}

void write_front_face(const std::string& path, const std::vector<int>& vertices) {
  std::string text;
  for (int v : vertices) text += std::to_string(v) + "\n";
  write_file_atomic(path, text);
}

std::string with_row_key(std::string text, const std::string& key, const std::vector<nlohmann::json>& rows) {
  std::string lines;
  for (size_t i = 0; i < rows.size(); ++i) lines += (i ? ",\n  " : "\n  ") + rows[i].dump();
  const size_t close = text.rfind('}');
  text.erase(close);
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  return text + ",\n \"" + key + "\": [" + lines + "\n ]\n}";
}

nlohmann::json recipe_meta(const ExpressionRecipe& r) {
  nlohmann::json shapes = nlohmann::json::array();
  for (auto& s : r.shapes) shapes.push_back({{"name", s.name}, {"weight", s.weight}});
  return shapes;
}

nlohmann::json synth_meta(const SynthOptions& o, const SynthRun& run) {
  const SynthesisGeometry& geo = run.geo;
  const int K = run.modes, K_all = int(geo.model.identity.size());
  const bool dr_space = o.identity_space == "dr";
  nlohmann::json meta;
  meta["generator"] = "meshgrad synth";
  meta["units"] = "mm";
  meta["source"] = {
      {"model", "ICT-FaceKit face area (data/ict-face)"},
      {"model_units", "cm"},
      {"scale_to_output", kMillimetresPerCentimetre},
      {"ict_source", geo.model.source.empty() ? nlohmann::json() : nlohmann::json::parse(geo.model.source)}};
  meta["seed"] = o.seed;
  // Threads and --quiet are left out on purpose: they must not change a byte of the output.
  meta["arguments"] = {
      {"identities", o.identities},      {"expressions", o.expressions}, {"seed", o.seed},
      {"vertices", o.vertices},          {"identity_modes", K},          {"intensity_jitter", o.intensity_jitter},
      {"jaw_hinge_deg", o.jaw_hinge_deg}};
  if (dr_space) meta["arguments"]["identity_space"] = "dr";  // absent: "positions", as before the flag
  meta["decimation"] = run.decimation;
  meta["identity_weights"] = {
      {"distribution", msg("N(0, 1) per mode, the first ", K, " of ", K_all, " modes (all ", K_all, " drawn)")},
      {"rng", "mg::ag::Rng(seed).split(1).split(i), Box-Muller normals"}};
  meta["identity_weights"]["space"] =
      dr_space
          ? "dr: identity i = DR decode of sum_k w_ik DR(neutral + identity[k]), DR relative to the generic neutral"
          : "positions: identity i = neutral + sum_k w_ik identity[k]";
  nlohmann::json variation = geometry_meta(geo);
  variation["intensity"] = msg(
      "f_ij ~ U(1 - J, 1 + J), J = ", o.intensity_jitter,
      ", rounded to 1e-6, from mg::ag::Rng(seed).split(5).split(i).split(j); scales every blendshape weight of recipe j-1 and the jaw angle");
  variation["jaw"] = msg(
      "jaw angle = f_ij * w_jawOpen * ", o.jaw_hinge_deg,
      " deg, applied after the transfer: p' = h_i + R_x(b_v * angle)(p - h_i), h_i = identity i's hinge (x = 0), b_v from the jawOpen blendshape (docs/data.md)");
  meta["performer_variation"] = variation;
  meta["front_face"] = {
      {"file", "front_face.txt"},
      {"vertices", geo.front_face.size()},
      {"full_resolution_vertices", geo.full_front_face},
      {"rule", msg("generic full-resolution vertices within ", kFrontFaceRadius,
                   " x eye_mouth_mm of the nose tip, mapped through the decimation's kept vertices")}};
  return meta;
}

SynthResult synthesize(const SynthOptions& o) {
  check_synth_options(o);
  if (o.layout == "coma") return synthesize_coma(o);

  Progress progress("synth", o.quiet);
  const SynthRun run = start_synth_run(o);
  const IctModel& model = run.geo.model;
  const mesh::Faces& F = model.neutral.F;
  const mesh::Vertices& generic = model.neutral.V;
  auto recipes = make_recipes(model, o.expressions - 1, o.seed);

  const int N = o.identities, R = int(recipes.size());
  // Performer variation: intensity f_ij (1 without jitter) and jaw angle (degrees) per (i, j ≥ 1).
  const auto perf = performer_variation(o, recipes);
  const bool per_identity_sources = o.intensity_jitter > 0.0;

  // Source side of the transfers: generic neutral -> generic expression. Shared by all identities
  // when every performer has intensity 1; else one per (identity, expression), inside the loop.
  std::vector<mesh::Vertices> offsets;
  for (auto& r : recipes) offsets.push_back(recipe_offset(model, r));
  std::vector<mesh::SourceGradients> sources;
  if (!per_identity_sources)
    for (auto& d : offsets) sources.push_back(mesh::source_gradients(generic, generic + d, F));

  StagingDir out(o.out, "meta.json");
  for_each_item(N, o.threads, progress, "identity", [&](int i) {
    const mesh::Mesh m{run.neutral(i), F, {}};
    std::string dir = identity_dir(out.path(), i);
    std::filesystem::create_directories(dir);
    mesh::write_mesh(dir + "/shape_0.obj", m);
    if (R == 0) return;
    mesh::DeformationTransfer dt(m.V, F);  // factor once per identity, reuse for every expression
    for (int j = 0; j < R; ++j) {
      const double f = perf.factor[size_t(i)][size_t(j)], angle = perf.jaw_deg[size_t(i)][size_t(j)];
      const mesh::Vertices V =
          per_identity_sources
              ? run.perform(dt, i, mesh::source_gradients(generic, generic + f * offsets[size_t(j)], F), angle)
              : run.perform(dt, i, sources[size_t(j)], angle);
      mesh::write_mesh(dir + "/shape_" + std::to_string(j + 1) + ".obj", mesh::Mesh{V, F, {}});
    }
  });
  write_front_face(out.file("front_face.txt"), run.geo.front_face);

  nlohmann::json meta = synth_meta(o, run);
  meta["layout"] = "fwh";
  meta["counts"] = {{"identities", N},
                    {"expressions", o.expressions},
                    {"vertices", generic.rows()},
                    {"faces", F.rows()},
                    {"identity_modes", run.modes}};
  meta["performer_variation"]["per_identity"] =
      "the last key, performers: one line per identity: hinge_mm [y, z], intensity and jaw_deg for shape_1 .. shape_{E-1}";
  nlohmann::json rj = nlohmann::json::array();
  rj.push_back({{"file", "shape_0.obj"}, {"name", "neutral"}, {"blendshapes", nlohmann::json::array()}});
  for (size_t j = 0; j < recipes.size(); ++j)
    rj.push_back({{"file", "shape_" + std::to_string(j + 1) + ".obj"},
                  {"name", recipes[j].name},
                  {"blendshapes", recipe_meta(recipes[j])}});
  meta["expressions"] = rj;
  meta["transfer"] =
      "deformation transfer (Sumner & Popovic 2004) of generic neutral -> generic + sum b_e expression[e] onto each identity's neutral";
  std::vector<nlohmann::json> rows;
  for (int i = 0; i < N; ++i)
    rows.push_back({{"identity", i + 1},
                    {"hinge_mm", {run.hinges[size_t(i)].y(), run.hinges[size_t(i)].z()}},
                    {"intensity", perf.factor[size_t(i)]},
                    {"jaw_deg", perf.jaw_deg[size_t(i)]}});
  write_file_atomic(out.file("meta.json"), with_row_key(meta.dump(1), "performers", rows) + "\n");
  out.commit();
  progress.finish_line(
      msg(N, " identities x ", o.expressions, " expressions, ", generic.rows(), " vertices -> ", o.out));
  return {N, o.expressions, int(generic.rows()), int(F.rows()), progress.seconds()};
}

}  // namespace mg::data
