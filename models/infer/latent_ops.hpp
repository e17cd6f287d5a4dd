#pragma once
// What the disentangled codes are for (paper §5): expression transfer, latent interpolation
// (Fig. 4), and codes as JSON. Meshes are #V by 3 (mm) with the model's reference topology.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "models/infer/trained_model.hpp"

namespace mg::model {

// §5.1: the expression code of `source` with the identity code of `target`, decoded through the
// fusion network and DR decode.
mesh::Vertices transfer_expression(const TrainedModel& m, const mesh::Vertices& source, const mesh::Vertices& target);

// §5.2: z_id and z_exp interpolated separately between A (t = 0) and B (t = 1) in steps of `step`:
// cell (i, j) has z_id = lerp(A, B, t_i) and z_exp = lerp(A, B, t_j).
struct InterpolationCell {
  int i = 0, j = 0;
  double t_id = 0, t_exp = 0;
  mesh::Vertices V;
};
std::vector<double> interpolation_steps(double step);  // 0, step, ..., 1 (1 always included); step in (0, 1]
std::vector<InterpolationCell> interpolate(const TrainedModel& m, const mesh::Vertices& A, const mesh::Vertices& B,
                                           double step);

nlohmann::json codes_to_json(const Codes& c);
// Throws mg::Error naming `file` and the key on a missing key or a non-numeric entry.
Codes codes_from_json(const nlohmann::json& j, const std::string& file);

}  // namespace mg::model
