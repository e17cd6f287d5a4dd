#pragma once
// DR-space augmentation of identities (paper §3.4, docs/data.md): interpolate m training identities'
// neutral DR features with coefficients drawn in polar coordinates, decode the result to a mesh
// and re-encode it, so that every augmented feature is the DR of a real mesh.
#include <cstdint>
#include <string>
#include <vector>

#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"

namespace mg::data {

// (r, θ_1..θ_{m−1}) -> (a_1..a_m), docs/data.md:
//   a_1 = r cos θ_1,  a_k = r (Π_{l<k} sin θ_l) cos θ_k,  a_m = r Π_{l<m} sin θ_l.
// Σ a_k² = r²; with θ ∈ [0, π/2] every a_k ≥ 0.
std::vector<double> polar_to_cartesian(double r, const std::vector<double>& theta);

struct AugmentDraw {
  std::vector<int> sources;          // m distinct identities, drawn from the candidates
  std::vector<double> coefficients;  // a_1..a_m
  double r = 0;
};

// Draw n of a run seeded with seed: m distinct candidates (uniform, without replacement),
// r ~ U(0.5, 1.2), θ ~ U(0, π/2). Depends only on (seed, n, candidates, m, signed_), not on other draws.
// signed_ (docs/data.md, "Signed augmentation") then gives each a_k a random sign, drawn after θ,
// so that the unsigned draws stay the paper's, bit for bit.
AugmentDraw draw_augmentation(uint64_t seed, uint64_t n, const std::vector<int>& candidates, int m,
                              bool signed_ = false);

// Refuses (mg::UsageError) an augmentation whose arrays would not fit in physical memory, before
// they are allocated: count × (V × 9 float32 features + m sources and coefficients); the message
// gives the bytes it would need. `what` names the option (e.g. "prepare: --augment").
void check_augmentation_memory(int64_t count, int64_t vertices, int m, const std::string& what);

// Σ a_k · DR_k, decoded by `decoder` (the reference's factorisation) and re-encoded: #V by 9.
// dr_of[s] is the #V by 9 neutral DR of identity s. Throws mg::Error if the decoded mesh has a
// non-finite position.
mesh::Features augment_identity(const AugmentDraw& draw, const std::vector<mesh::Features>& dr_of,
                                const mesh::DrReference& ref, const mesh::DrDecoder& decoder,
                                mesh::Vertices* decoded = nullptr);

}  // namespace mg::data
