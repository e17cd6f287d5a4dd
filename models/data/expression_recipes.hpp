#pragma once
// The expressions `meshgrad synth` writes: shape_j (j ≥ 1) is recipe j−1, a weighted sum of
// 1–3 ICT blendshapes on the generic face, transferred to each identity (docs/data.md lists them).
#include <cstdint>
#include <string>
#include <vector>

#include "models/data/ict_model.hpp"

namespace mg::data {

struct BlendWeight {
  std::string name;  // an ICT expression name (meta.json expression_names)
  double weight;     // in [0, 1]
};

struct ExpressionRecipe {
  std::string name;                 // e.g. "jaw_open"
  std::vector<BlendWeight> shapes;  // 1–3 entries
};

// The fixed, documented list (symmetric and asymmetric, most distinct first).
const std::vector<ExpressionRecipe>& fixed_recipes();

// count recipes: the fixed list first; beyond it, recipes drawn deterministically from seed
// (1–3 distinct blendshapes of the model, weights U(0.3, 1.0)), named "random_<k>".
// Throws mg::Error if a fixed recipe names a blendshape the model does not have.
std::vector<ExpressionRecipe> make_recipes(const IctModel& model, int count, uint64_t seed);

// Σ_e b_e · expression[e] for one recipe: #V by 3 offsets (the model's units and vertices).
mesh::Vertices recipe_offset(const IctModel& model, const ExpressionRecipe& recipe);

}  // namespace mg::data
