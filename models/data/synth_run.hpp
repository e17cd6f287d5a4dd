#pragma once
// What synth's two layouts share (synth.cpp writes fwh, synth_coma.cpp writes coma): the options
// check, the model at synthesis resolution, each identity's weights, neutral and hinge, one
// expression performed on an identity (deformation transfer, then the jaw about the identity's own
// hinge), the performer intensities and the meta.json parts that describe all of that. Both
// layouts build their files from these, so an identity or an expression is the same in either.
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "mesh/deformation_transfer.hpp"
#include "mesh/dr_decode.hpp"
#include "models/data/expression_recipes.hpp"
#include "models/data/synth.hpp"

namespace mg::data {

constexpr double kMillimetresPerCentimetre = 10.0;

// The per-run state both layouts read: the model and regions at synthesis resolution, and the
// identities (weights, hinges, the DR-space decoder when identity_space is "dr").
struct SynthRun {
  SynthesisGeometry geo;
  nlohmann::json decimation;
  int modes = 0;                             // K: the identity modes in use
  std::vector<std::vector<double>> weights;  // [i][k], all of the model's modes drawn whatever K
  std::vector<Eigen::Vector3d> hinges;       // [i]: identity i's jaw hinge, mm
  std::unique_ptr<mesh::DrDecoder> dr_decoder;
  std::vector<mesh::Features> mode_dr;  // identity_space "dr": each mode's DR, relative to the generic neutral

  // Identity i's neutral (throws when a DR decode gives non-finite positions).
  mesh::Vertices neutral(int i) const;
  // The generic face deformed as src says, transferred by dt (identity i's factorisation), its jaw
  // then turned by jaw_deg degrees about identity i's hinge (0: no turn).
  mesh::Vertices perform(const mesh::DeformationTransfer& dt, int i, const mesh::SourceGradients& src,
                         double jaw_deg) const;
};

// Throws mg::UsageError for an option no layout accepts (counts, ranges, the identity space).
void check_synth_options(const SynthOptions& o);
// Loads and restricts the model, draws every identity's weights and hinge.
SynthRun start_synth_run(const SynthOptions& o);

struct PerformerVariation {
  std::vector<std::vector<double>> factor;   // [i][j−1]: f_ij, rounded to 1e-6 (meta.json shows what was applied)
  std::vector<std::vector<double>> jaw_deg;  // [i][j−1]: f_ij · w_jawOpen · DEG, 0 without jawOpen or hinge
};
// f_ij comes from its own stream (seed, i, j), so it does not depend on N, E or the thread count.
PerformerVariation performer_variation(const SynthOptions& o, const std::vector<ExpressionRecipe>& recipes);

// meta.json's keys that do not depend on the layout: generator, units, source, seed, decimation,
// identity_weights, performer_variation (landmarks, hinge, the intensity and jaw rules) and front_face.
nlohmann::json synth_meta(const SynthOptions& o, const SynthRun& run);
// The blendshapes of a recipe as meta.json lists them.
nlohmann::json recipe_meta(const ExpressionRecipe& r);
// text (an indented JSON object) with a last key holding one compact line per row: nlohmann's
// indented dump would give every number its own line.
std::string with_row_key(std::string text, const std::string& key, const std::vector<nlohmann::json>& rows);
void write_front_face(const std::string& path, const std::vector<int>& vertices);

// synthesize() for layout "coma" (synth_coma.cpp).
SynthResult synthesize_coma(const SynthOptions& o);

}  // namespace mg::data
