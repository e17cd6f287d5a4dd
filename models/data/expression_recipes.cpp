#include "models/data/expression_recipes.hpp"

#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"
#include "models/data/data_rng.hpp"

namespace mg::data {

const std::vector<ExpressionRecipe>& fixed_recipes() {
  // Ordered so that small E still covers the mouth, the eyes, the brows and an asymmetric one.
  static const std::vector<ExpressionRecipe> r = {
      {"jaw_open", {{"jawOpen", 0.8}}},
      {"smile", {{"mouthSmile_L", 0.7}, {"mouthSmile_R", 0.7}}},
      {"surprise", {{"browInnerUp_L", 0.9}, {"browInnerUp_R", 0.9}, {"jawOpen", 0.4}}},
      {"pucker", {{"mouthPucker", 0.9}}},
      {"smile_left", {{"mouthSmile_L", 0.9}, {"eyeSquint_L", 0.5}}},
      {"brow_down", {{"browDown_L", 0.8}, {"browDown_R", 0.8}}},
      {"blink", {{"eyeBlink_L", 1.0}, {"eyeBlink_R", 1.0}}},
      {"cheek_puff", {{"cheekPuff_L", 0.8}, {"cheekPuff_R", 0.8}}},
      {"jaw_left", {{"jawLeft", 0.7}, {"mouthLeft", 0.5}}},
      {"wink_right", {{"eyeBlink_R", 1.0}, {"cheekSquint_R", 0.5}, {"mouthSmile_R", 0.4}}},
      {"sneer_left", {{"noseSneer_L", 0.8}, {"mouthUpperUp_L", 0.6}}},
      {"frown", {{"mouthFrown_L", 0.8}, {"mouthFrown_R", 0.8}, {"mouthShrugLower", 0.5}}},
      {"funnel", {{"mouthFunnel", 0.8}, {"jawOpen", 0.2}}},
      {"stretch", {{"mouthStretch_L", 0.7}, {"mouthStretch_R", 0.7}, {"jawOpen", 0.3}}},
      {"eyes_wide", {{"eyeWide_L", 1.0}, {"eyeWide_R", 1.0}}},
      {"brows_up", {{"browOuterUp_L", 0.9}, {"browOuterUp_R", 0.9}}},
      {"jaw_right_open", {{"jawRight", 0.6}, {"jawOpen", 0.4}}},
      {"lips_roll", {{"mouthRollLower", 0.8}, {"mouthRollUpper", 0.8}}},
      {"dimple", {{"mouthDimple_L", 0.8}, {"mouthDimple_R", 0.8}}},
      {"jaw_forward", {{"jawForward", 0.8}, {"mouthShrugUpper", 0.5}}},
  };
  return r;
}

std::vector<ExpressionRecipe> make_recipes(const IctModel& model, int count, uint64_t seed) {
  std::vector<ExpressionRecipe> out;
  const auto& fixed = fixed_recipes();
  for (int k = 0; k < count && k < int(fixed.size()); ++k) {
    for (auto& s : fixed[size_t(k)].shapes) model.expression_index(s.name);  // validates the name
    out.push_back(fixed[size_t(k)]);
  }
  const int n_shapes = int(model.expression_names.size());
  for (int k = int(out.size()); k < count; ++k) {
    auto rng = DataRng::stream(seed, Stream::SynthRecipe, uint64_t(k));
    int n = 1 + int(rng.below(3));
    std::vector<int> picked;
    while (int(picked.size()) < std::min(n, n_shapes)) {
      int e = int(rng.below(uint64_t(n_shapes)));
      if (std::find(picked.begin(), picked.end(), e) == picked.end()) picked.push_back(e);
    }
    ExpressionRecipe r{"random_" + std::to_string(k), {}};
    for (int e : picked) {
      // Weights rounded to 1e-3 so that meta.json shows them exactly as they were applied.
      double w = std::round(rng.uniform(0.3, 1.0) * 1000.0) / 1000.0;
      r.shapes.push_back({model.expression_names[size_t(e)], w});
    }
    out.push_back(std::move(r));
  }
  return out;
}

mesh::Vertices recipe_offset(const IctModel& model, const ExpressionRecipe& recipe) {
  mesh::Vertices d = mesh::Vertices::Zero(model.neutral.V.rows(), 3);
  for (auto& s : recipe.shapes) d += s.weight * model.expression[size_t(model.expression_index(s.name))];
  return d;
}

}  // namespace mg::data
