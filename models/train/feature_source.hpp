#pragma once
// The network's per-vertex features of a prepared dataset, normalised to [-0.9, 0.9] per
// dimension (docs/dr.md), for either feature kind of the model config:
//   dr         d = 9: the prepared DR features and the prepared training-split normalisation.
//   euclidean  d = 3: vertex positions (mm) of the same meshes (the "w/o DR" ablation and the autoencoders);
//              min–max over the training split's meshes like the DR statistics; the augmented
//              identities are the prepared augmented DR features decoded to meshes (docs/model.md).
//              With Scaling::Standardise (the coma variant), per feature (x − mean) / std over the
//              training split's meshes instead, as COMA normalises each vertex; written as the same
//              min–max map with min, max = mean ∓ 0.9 std, so the run folder and every reader stay as
//              they are.
// Rows are V·d floats, row-major #V by d.
#include <vector>

#include "models/data/loader.hpp"
#include "models/net/model_config.hpp"

namespace mg::model {

enum class Scaling { MinMax, Standardise };
// The scaling a model's features use: Standardise for the coma variant, MinMax otherwise.
inline Scaling scaling_of(const ModelConfig& m) {
  return m.variant == Variant::Coma ? Scaling::Standardise : Scaling::MinMax;
}

class FeatureSource {
 public:
  FeatureSource(const data::PreparedData& prep, FeatureKind kind, Scaling scaling = Scaling::MinMax);

  int vertices() const { return V_; }
  int dim() const { return d_; }
  int64_t row() const { return int64_t(V_) * d_; }
  FeatureKind kind() const { return kind_; }

  // Normalised rows written to out (row() floats).
  void G(int mesh, float* out) const;      // G_ori of mesh k
  void G_id(int mesh, float* out) const;   // its identity's neutral
  void G_exp(int mesh, float* out) const;  // its expression on the mean face
  void G_aug(int n, float* out) const;     // augmented identity n
  void G_mean(float* out) const;           // Ḡ
  int augmented() const { return n_aug_; }

  const data::Normalisation& normalisation() const { return norm_; }
  const data::PreparedData& prep() const { return prep_; }

 private:
  void put(const float* raw, float* out) const { norm_.normalise(raw, out, 1); }
  const data::PreparedData& prep_;
  FeatureKind kind_;
  int V_ = 0, d_ = 9, n_aug_ = 0;
  data::Normalisation norm_;
  // euclidean only: raw float positions, one row per mesh / expression target / augmented identity
  std::vector<float> pos_, pos_exp_, pos_aug_, pos_mean_;
};

// The raw (un-normalised) row of a mesh's features in this kind: DR (relative to ref) or positions.
// Used by transfer/encode for meshes that are not in the prepared data.
std::vector<float> raw_features(FeatureKind kind, const mesh::Vertices& V, const mesh::Vertices& reference,
                                const mesh::Faces& F);

}  // namespace mg::model
