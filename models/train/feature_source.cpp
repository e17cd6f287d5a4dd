#include "models/train/feature_source.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "mesh/dr_decode.hpp"
#include "mesh/dr_encode.hpp"

namespace mg::model {

namespace {

void append_positions(std::vector<float>& dst, const mesh::Vertices& V) {
  for (int64_t i = 0; i < V.rows(); ++i)
    for (int c = 0; c < 3; ++c) dst.push_back(float(V(i, c)));
}

}  // namespace

FeatureSource::FeatureSource(const data::PreparedData& prep, FeatureKind kind, Scaling scaling)
    : prep_(prep), kind_(kind), V_(prep.vertices()), n_aug_(prep.augmented()) {
  if (scaling == Scaling::Standardise && kind != FeatureKind::Euclidean)
    throw Error("FeatureSource: per-vertex standardisation is for Euclidean features");
  if (kind == FeatureKind::DR) {
    d_ = 9;
    norm_ = prep.normalisation();
    return;
  }
  d_ = 3;
  const size_t row = size_t(V_) * 3;
  for (int k = 0; k < prep.meshes(); ++k) append_positions(pos_, prep.mesh(k));
  for (int t = 0; t < prep.expression_targets(); ++t) append_positions(pos_exp_, prep.exp_mesh(t));
  append_positions(pos_mean_, prep.reference());
  if (n_aug_ > 0) {
    mesh::DrReference ref = mesh::make_dr_reference(prep.reference(), prep.faces());
    mesh::DrDecoder dec(ref);
    pos_aug_.resize(size_t(n_aug_) * row);
    for (int n = 0; n < n_aug_; ++n) {
      mesh::Vertices v = dec.decode(data::PreparedData::to_features(prep.G_aug(n), V_));
      for (size_t i = 0; i < row; ++i) pos_aug_[size_t(n) * row + i] = float(v.data()[i]);
    }
  }
  // Statistics over the training split's meshes only (docs/data.md: test identities never in them).
  if (scaling == Scaling::Standardise) {
    std::vector<double> sum(row, 0.0), sq(row, 0.0);
    const std::vector<int>& train = prep.train_meshes();
    for (int k : train)
      for (size_t i = 0; i < row; ++i) sum[i] += pos_[size_t(k) * row + i];
    const double n = double(std::max<size_t>(train.size(), 1));
    for (int k : train)
      for (size_t i = 0; i < row; ++i) {
        const double c = pos_[size_t(k) * row + i] - sum[i] / n;
        sq[i] += c * c;
      }
    norm_.min.resize(row);
    norm_.max.resize(row);
    for (size_t i = 0; i < row; ++i) {
      const double mean = sum[i] / n, sd = std::sqrt(sq[i] / n);  // np.std, as COMA's FaceData
      norm_.min[i] = mean - 0.9 * sd;
      norm_.max[i] = mean + 0.9 * sd;
    }
    return;
  }
  norm_.min.assign(row, std::numeric_limits<double>::infinity());
  norm_.max.assign(row, -std::numeric_limits<double>::infinity());
  for (int k : prep.train_meshes())
    for (size_t i = 0; i < row; ++i) {
      const double x = pos_[size_t(k) * row + i];
      norm_.min[i] = std::min(norm_.min[i], x);
      norm_.max[i] = std::max(norm_.max[i], x);
    }
}

void FeatureSource::G(int k, float* out) const {
  put(kind_ == FeatureKind::DR ? prep_.G(k) : pos_.data() + size_t(k) * size_t(row()), out);
}
void FeatureSource::G_id(int k, float* out) const { G(prep_.identity_mesh(prep_.mesh_identity(k)), out); }
void FeatureSource::G_exp(int k, float* out) const {
  const int t = prep_.exp_target(k);
  put(kind_ == FeatureKind::DR ? prep_.G_exp_target(t) : pos_exp_.data() + size_t(t) * size_t(row()), out);
}
void FeatureSource::G_aug(int n, float* out) const {
  put(kind_ == FeatureKind::DR ? prep_.G_aug(n) : pos_aug_.data() + size_t(n) * size_t(row()), out);
}
void FeatureSource::G_mean(float* out) const { put(kind_ == FeatureKind::DR ? prep_.G_mean() : pos_mean_.data(), out); }

std::vector<float> raw_features(FeatureKind kind, const mesh::Vertices& V, const mesh::Vertices& reference,
                                const mesh::Faces& F) {
  std::vector<float> out;
  if (kind == FeatureKind::Euclidean) {
    append_positions(out, V);
    return out;
  }
  mesh::Features g = mesh::dr_encode(mesh::make_dr_reference(reference, F), V);
  out.resize(size_t(g.size()));
  for (int64_t i = 0; i < g.size(); ++i) out[size_t(i)] = float(g.data()[i]);
  return out;
}

}  // namespace mg::model
