// synth --layout coma: COMA-style expression sequences (docs/data.md, "COMA-style sequences").
//   DIR/{subject}/{sequence}/{sequence}.{t:06}.ply   t = 1..T, millimetres, PLY (binary float32)
// Subject s is synth's identity s (the same weights, neutral and hinge as in the fwh layout);
// sequence q is COMA's q-th sequence as a recipe of ICT blendshapes. Frame t is that recipe at
// intensity f_sq · c(t) (c: a raised cosine from 0 to 1 at the middle frame and back to 0), varied
// a little per frame, transferred onto the subject's neutral and its jaw turned about the
// subject's hinge, exactly as synth makes an expression (synth_run.hpp).
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "autograd/base/atomic_file.hpp"
#include "autograd/base/error.hpp"
#include "autograd/base/progress.hpp"
#include "mesh/io.hpp"
#include "models/data/data_rng.hpp"
#include "models/data/parallel_items.hpp"
#include "models/data/staging_dir.hpp"
#include "models/data/synth_run.hpp"

namespace mg::data {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxFrames = 10000;

// The subject folders COMA ships, in natural order (the reader's order); subject s ≥ 12 is
// FaceTalk_synth_{s+1}_TA, which sorts after them.
const char* const kComaSubjects[] = {
    "FaceTalk_170725_00137_TA", "FaceTalk_170728_03272_TA", "FaceTalk_170731_00024_TA", "FaceTalk_170809_00138_TA",
    "FaceTalk_170811_03274_TA", "FaceTalk_170811_03275_TA", "FaceTalk_170904_00128_TA", "FaceTalk_170904_03276_TA",
    "FaceTalk_170908_03277_TA", "FaceTalk_170912_03278_TA", "FaceTalk_170913_03279_TA", "FaceTalk_170915_00223_TA"};
constexpr int kComaSubjectCount = int(sizeof kComaSubjects / sizeof kComaSubjects[0]);

std::string subject_name(int s) {
  return s < kComaSubjectCount ? kComaSubjects[s] : "FaceTalk_synth_" + std::to_string(s + 1) + "_TA";
}

// COMA's 12 sequences, in natural order (so sequence q is the reader's expression label q), as 1–4
// ICT blendshapes, left and right together. ICT has no shape for every COMA motion; these are the
// nearest (docs/data.md lists them).
const std::vector<ExpressionRecipe>& coma_recipes() {
  static const std::vector<ExpressionRecipe> r = {
      {"bareteeth",
       {{"mouthUpperUp_L", 0.8}, {"mouthUpperUp_R", 0.8}, {"mouthLowerDown_L", 0.7}, {"mouthLowerDown_R", 0.7}}},
      {"cheeks_in", {{"mouthPucker", 0.6}, {"mouthFunnel", 0.4}}},
      {"eyebrow", {{"browInnerUp_L", 0.9}, {"browInnerUp_R", 0.9}, {"browOuterUp_L", 0.6}, {"browOuterUp_R", 0.6}}},
      {"high_smile", {{"mouthSmile_L", 1.0}, {"mouthSmile_R", 1.0}, {"jawOpen", 0.2}}},
      {"lips_back", {{"mouthStretch_L", 0.8}, {"mouthStretch_R", 0.8}}},
      {"lips_up", {{"mouthShrugUpper", 0.8}, {"mouthFunnel", 0.4}}},
      {"mouth_down", {{"mouthFrown_L", 0.9}, {"mouthFrown_R", 0.9}}},
      {"mouth_extreme", {{"jawOpen", 1.0}, {"mouthStretch_L", 0.5}, {"mouthStretch_R", 0.5}}},
      {"mouth_middle", {{"mouthRollLower", 0.7}, {"mouthRollUpper", 0.7}}},
      {"mouth_open", {{"jawOpen", 0.7}}},
      {"mouth_side", {{"mouthLeft", 0.8}, {"jawLeft", 0.4}}},
      {"mouth_up", {{"mouthShrugLower", 0.9}, {"mouthPress_L", 0.4}, {"mouthPress_R", 0.4}}},
  };
  return r;
}

std::string frame_file(const std::string& sequence, int t) {
  char n[24];
  std::snprintf(n, sizeof n, ".%06d.ply", t + 1);
  return sequence + n;
}

// c(t) = (1 − cos(π t / m)) / 2 up to the apex frame m = ⌊T/2⌋, then back down to 0 at frame T − 1:
// frame 0 and the last frame are the neutral, frame m the apex (c = 1 exactly).
double curve(int t, int T) {
  const int m = T / 2;
  const double x = t <= m ? double(t) / m : double(T - 1 - t) / (T - 1 - m);
  return 0.5 * (1.0 - std::cos(kPi * x));
}

double round6(double x) { return std::round(x * 1e6) / 1e6; }

// What subject i does in frame t of sequence q: the intensity and each blendshape's weight, both
// rounded to 1e-6 and applied as rounded (meta.json shows them exactly).
struct SequencePlan {
  std::vector<double> intensity;            // [t]: s_t = f · c(t) · (1 + J (1 − c) e_t)
  std::vector<std::vector<double>> weight;  // [t][e]: s_t · b_e · (1 + J (1 − c) d_te)
};

// The jitter tapers to 0 at the apex, so the apex frame is the recipe at f exactly and the
// sequence's largest. e_t, then d_te for each e, from the stream (seed, i, q): a frame's numbers do
// not depend on T, the other subjects or the thread count.
SequencePlan plan_sequence(const SynthOptions& o, int i, int q, const ExpressionRecipe& r, double f) {
  auto rng = DataRng::stream(o.seed, Stream::SynthFrame, uint64_t(i), uint64_t(q + 1));
  SequencePlan p;
  for (int t = 0; t < o.frames; ++t) {
    const double c = curve(t, o.frames), jitter = o.frame_jitter * (1.0 - c);
    const double s = round6(f * c * (1.0 + jitter * rng.uniform(-1.0, 1.0)));
    std::vector<double> w;
    for (auto& b : r.shapes) w.push_back(round6(s * b.weight * (1.0 + jitter * rng.uniform(-1.0, 1.0))));
    p.intensity.push_back(s);
    p.weight.push_back(std::move(w));
  }
  return p;
}

void check_coma_options(const SynthOptions& o) {
  const int Q = int(coma_recipes().size());
  if (o.expressions > Q)
    throw UsageError(msg("synth --layout coma: --expressions (sequences) must be in 1..", Q,
                         " (COMA's sequences), got ", o.expressions));
  if (o.frames < 3 || o.frames > kMaxFrames)
    throw UsageError(msg("synth --layout coma: --frames must be in 3..", kMaxFrames,
                         " (neutral, apex, neutral at the least), got ", o.frames));
  if (!(o.frame_jitter >= 0.0 && o.frame_jitter <= kMaxFrameJitter))
    throw UsageError(
        msg("synth --layout coma: --frame-jitter must be in [0, ", kMaxFrameJitter, "], got ", o.frame_jitter));
}

}  // namespace

SynthResult synthesize_coma(const SynthOptions& o) {
  check_coma_options(o);
  Progress progress("synth", o.quiet);
  const SynthRun run = start_synth_run(o);
  const IctModel& model = run.geo.model;
  const mesh::Faces& F = model.neutral.F;
  const mesh::Vertices& generic = model.neutral.V;
  const std::vector<ExpressionRecipe> recipes(coma_recipes().begin(), coma_recipes().begin() + o.expressions);
  for (auto& r : recipes)
    for (auto& s : r.shapes) model.expression_index(s.name);  // validates the names against the model
  const int S = o.identities, Q = o.expressions, T = o.frames;
  const auto perf = performer_variation(o, recipes);  // f_sq: the fwh layout's f_ij for these recipes
  std::vector<std::vector<SequencePlan>> plans(static_cast<size_t>(S));
  for (int i = 0; i < S; ++i)
    for (int q = 0; q < Q; ++q)
      plans[size_t(i)].push_back(plan_sequence(o, i, q, recipes[size_t(q)], perf.factor[size_t(i)][size_t(q)]));

  StagingDir out(o.out, "meta.json");
  for_each_item(S, o.threads, progress, "subject", [&](int i) {
    const mesh::Vertices neutral = run.neutral(i);
    mesh::DeformationTransfer dt(neutral, F);  // factor once per subject, reuse for every frame
    for (int q = 0; q < Q; ++q) {
      const ExpressionRecipe& r = recipes[size_t(q)];
      const SequencePlan& plan = plans[size_t(i)][size_t(q)];
      const std::string dir = out.path() + "/" + subject_name(i) + "/" + r.name;
      std::filesystem::create_directories(dir);
      for (int t = 0; t < T; ++t) {
        ExpressionRecipe frame{r.name, r.shapes};
        double jaw_deg = 0.0;
        for (size_t e = 0; e < frame.shapes.size(); ++e) {
          frame.shapes[e].weight = plan.weight[size_t(t)][e];
          if (frame.shapes[e].name == "jawOpen") jaw_deg = frame.shapes[e].weight * o.jaw_hinge_deg;
        }
        // Intensity 0 (the first and the last frame) is the neutral itself, not a transfer of no motion.
        const mesh::Vertices V =
            plan.intensity[size_t(t)] == 0.0
                ? neutral
                : run.perform(dt, i, mesh::source_gradients(generic, generic + recipe_offset(model, frame), F),
                              jaw_deg);
        mesh::write_mesh(dir + "/" + frame_file(r.name, t), mesh::Mesh{V, F, {}});
      }
    }
  });
  write_front_face(out.file("front_face.txt"), run.geo.front_face);

  nlohmann::json meta = synth_meta(o, run);
  meta["layout"] = "coma";
  meta["counts"] = {{"subjects", S},
                    {"sequences", Q},
                    {"frames_per_sequence", T},
                    {"meshes", S * Q * T},
                    {"vertices", generic.rows()},
                    {"faces", F.rows()},
                    {"identity_modes", run.modes}};
  meta["arguments"]["layout"] = "coma";
  meta["arguments"]["frames"] = T;
  meta["arguments"]["frame_jitter"] = o.frame_jitter;
  auto& variation = meta["performer_variation"];
  variation["intensity"] = msg(
      "f_sq ~ U(1 - J, 1 + J), J = ", o.intensity_jitter,
      ", rounded to 1e-6, from mg::ag::Rng(seed).split(5).split(s).split(q+1), s and q 0-based (the fwh layout's f_ij); the performer "
      "intensity of subject s in sequence q, scaling its intensity curve");
  variation["jaw"] = msg("jaw angle of a frame = its applied jawOpen weight * ", o.jaw_hinge_deg,
                         " deg, applied after the transfer about the subject's hinge, as in the fwh layout");
  variation["per_frame"] =
      "the last key, frames: one line per (subject, sequence) with the applied intensity and weights";
  const int m = T / 2;
  std::vector<double> c;
  for (int t = 0; t < T; ++t) c.push_back(curve(t, T));
  meta["sequence_curve"] = {
      {"rule", "c(t) = (1 - cos(pi t / m)) / 2 for t <= m, (1 - cos(pi (T-1-t) / (T-1-m))) / 2 after; m = floor(T/2)"},
      {"apex_frame", m},
      {"c", c},
      {"frame_jitter",
       msg("s_t = round6(f_sq c(t) (1 + F (1 - c(t)) e_t)), w_te = round6(s_t b_e (1 + F (1 - c(t)) d_te)), F = ",
           o.frame_jitter,
           ", e_t then d_te ~ U(-1, 1) per frame from mg::ag::Rng(seed).split(6).split(s).split(q+1), s and q 0-based; 0 at the apex")},
      {"neutral_frames", "intensity 0 (frame 0 and frame T-1): the subject's neutral, written as it is"}};
  nlohmann::json subjects = nlohmann::json::array(), sequences = nlohmann::json::array();
  for (int i = 0; i < S; ++i)
    subjects.push_back({{"folder", subject_name(i)},
                        {"identity", i + 1},
                        {"hinge_mm", {run.hinges[size_t(i)].y(), run.hinges[size_t(i)].z()}}});
  for (auto& r : recipes)
    sequences.push_back({{"folder", r.name},
                         {"files", frame_file(r.name, 0) + " .. " + frame_file(r.name, T - 1)},
                         {"apex_file", frame_file(r.name, m)},
                         {"blendshapes", recipe_meta(r)}});
  meta["subjects"] = subjects;
  meta["sequences"] = sequences;
  meta["transfer"] =
      "deformation transfer (Sumner & Popovic 2004) of generic neutral -> generic + sum w_te expression[e] onto each "
      "subject's neutral, one factorisation per subject";
  std::vector<nlohmann::json> rows;
  for (int i = 0; i < S; ++i)
    for (int q = 0; q < Q; ++q) {
      const SequencePlan& p = plans[size_t(i)][size_t(q)];
      rows.push_back({{"subject", subject_name(i)},
                      {"sequence", recipes[size_t(q)].name},
                      {"performer_intensity", perf.factor[size_t(i)][size_t(q)]},
                      {"intensity", p.intensity},
                      {"weights", p.weight}});
    }
  write_file_atomic(out.file("meta.json"), with_row_key(meta.dump(1), "frames", rows) + "\n");
  out.commit();
  progress.finish_line(
      msg(S, " subjects x ", Q, " sequences x ", T, " frames, ", generic.rows(), " vertices -> ", o.out));
  SynthResult res{S, Q, int(generic.rows()), int(F.rows()), progress.seconds()};
  res.frames = T;
  return res;
}

}  // namespace mg::data
