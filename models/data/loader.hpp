#pragma once
// Reading a prepared dataset (PREP, written by `meshgrad prepare`, format in docs/data.md) for
// training and evaluation. Training never re-reads mesh files: everything comes from the .npy
// arrays listed in PREP/manifest.json.
//
//   auto prep = mg::data::PreparedData::open("PREP");          // validates the manifest
//   mg::data::BatchIterator it(prep, mg::data::BatchSource::Train, 16, /*seed*/ 1);
//   mg::data::Batch b;
//   for (int epoch = 0; epoch < 50; ++epoch) {
//     it.start_epoch(epoch);                                   // seeded shuffle of this epoch
//     while (it.next(b)) { ... b.G, b.G_id, b.G_exp: [b.size, V, 9] normalised float32 ... }
//   }
//
// Features (G, G_id, G_exp, Ḡ, augmented G) are stored un-normalised (float32, #V by 9 each, the
// SPEC §3 order). The iterators hand them out NORMALISED to [−0.9, 0.9] per dimension with the
// training-split min/max (SPEC §3); denormalise() maps network outputs back.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "autograd/base/error.hpp"
#include "mesh/types.hpp"

namespace mg::data {

// Per-dimension min–max normalisation over the V·9 feature dimensions (SPEC §3):
//   x̂ = (x − centre) / half_range · 0.9,  centre = (max + min)/2, half_range = (max − min)/2.
// A dimension with max − min < 1e-12 (constant over the training data, e.g. on a fixed boundary)
// gets half_range = 1, so it maps to x − centre instead of dividing by zero.
struct Normalisation {
  std::vector<double> min, max;  // V·9 each, from the training split only (manifest "statistics")
  void normalise(const float* x, float* out, int64_t rows) const;    // rows × V·9 values
  void denormalise(const float* x, float* out, int64_t rows) const;  // the inverse
  std::vector<float> scale() const;  // V·9: un-normalised units per normalised unit (half_range/0.9), for losses
};

class PreparedData {
 public:
  // Reads and checks PREP/manifest.json and every array it names (missing key, missing file,
  // wrong dtype or shape -> mg::Error naming the file and the key). Loads the arrays into memory.
  static PreparedData open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const std::string& layout() const { return layout_; }   // "fwh" or "coma"
  int vertices() const { return n_vertices_; }            // V
  int meshes() const { return n_meshes_; }                // every mesh of the dataset (train + test)
  int identities() const { return int(identity_names_.size()); }
  int expressions() const { return int(expression_names_.size()); }
  int augmented() const { return n_aug_; }
  int expression_targets() const { return n_targets_; }   // fwh: = expressions(); coma: = meshes()
  const std::vector<std::string>& identity_names() const { return identity_names_; }
  const std::vector<std::string>& expression_names() const { return expression_names_; }

  // Split (SPEC §2): identity indices, ascending; meshes of those identities, ascending.
  const std::vector<int>& train_identities() const { return train_ids_; }
  const std::vector<int>& test_identities() const { return test_ids_; }
  const std::vector<int>& train_meshes() const { return train_meshes_; }
  const std::vector<int>& test_meshes() const { return test_meshes_; }
  bool is_test_identity(int identity) const;
  // A copy whose test split is `ids` (valid identity indices; sorted here), the training split,
  // normalisation and targets unchanged: `eval --identities train` evaluates on identities the
  // network was trained on, a diagnostic of fit against generalisation (docs/evaluation.md).
  PreparedData with_test_identities(std::vector<int> ids) const {
    std::sort(ids.begin(), ids.end());
    for (int i : ids)
      if (i < 0 || i >= identities()) throw Error(msg(dir_, ": identity index ", i, " out of range"));
    PreparedData p = *this;
    p.test_ids_ = std::move(ids);
    p.test_meshes_.clear();
    for (int k = 0; k < n_meshes_; ++k)
      if (p.is_test_identity(mesh_identity_[size_t(k)])) p.test_meshes_.push_back(k);
    return p;
  }

  // Per mesh k: its identity, expression label, the mesh that is its M_id, its expression target.
  int mesh_identity(int k) const { return mesh_identity_[size_t(k)]; }
  int mesh_expression(int k) const { return mesh_expression_[size_t(k)]; }
  int identity_mesh(int identity) const { return identity_mesh_[size_t(identity)]; }  // M_id = M(i, 0)
  int exp_target(int k) const { return mesh_exp_target_[size_t(k)]; }
  // fwh: mesh (i, j) is k = i·E + j.
  bool grid() const { return grid_; }

  // Geometry in millimetres (double). The reference is the mean neutral of the training identities.
  const mesh::Vertices& reference() const { return reference_; }  // #V by 3
  const mesh::Faces& faces() const { return faces_; }             // #F by 3
  mesh::Vertices mesh(int k) const;                               // M: #V by 3
  mesh::Vertices identity_mesh_vertices(int k) const { return mesh(identity_mesh(mesh_identity(k))); }  // M_id
  mesh::Vertices exp_mesh(int target) const;                      // M_exp of an expression target

  // Raw (un-normalised) float32 features, #V by 9 row-major, pointers into the loaded arrays.
  const float* G(int k) const { return dr_.data() + size_t(k) * row_; }
  const float* G_id(int k) const { return G(identity_mesh(mesh_identity(k))); }
  const float* G_exp_target(int target) const { return dr_exp_.data() + size_t(target) * row_; }
  const float* G_exp(int k) const { return G_exp_target(exp_target(k)); }
  const float* G_mean() const { return dr_mean_.data(); }  // Ḡ, DR of the mean neutral
  const float* G_aug(int n) const { return dr_aug_.data() + size_t(n) * row_; }
  static mesh::Features to_features(const float* g, int vertices);  // -> #V by 9 double, for DrDecoder

  const Normalisation& normalisation() const { return norm_; }

  // Optional front-face mask (PREP/front_face.npy, from the dataset's front_face.txt): vertex
  // indices, ascending, in [0, V), at least 3. Empty when PREP has none. Used by the authors'
  // evaluation protocol (docs/evaluation.md).
  const std::vector<int>& front_face() const { return front_face_; }

 private:
  std::string dir_, layout_;
  int n_vertices_ = 0, n_meshes_ = 0, n_aug_ = 0, n_targets_ = 0;
  size_t row_ = 0;  // V·9
  bool grid_ = false;
  std::vector<std::string> identity_names_, expression_names_;
  std::vector<int> train_ids_, test_ids_, train_meshes_, test_meshes_;
  std::vector<int> mesh_identity_, mesh_expression_, identity_mesh_, mesh_exp_target_, front_face_;
  mesh::Vertices reference_;
  mesh::Faces faces_;
  std::vector<double> meshes_, meshes_exp_;  // (meshes, V, 3), (targets, V, 3)
  std::vector<float> dr_, dr_exp_, dr_mean_, dr_aug_;
  Normalisation norm_;
  friend class BatchIterator;
};

// What a batch is made of:
//   Train:     training meshes: G = G(M), G_id = G(M_id), G_exp = G(M_exp)
//   Test:      test meshes, the same triplet (M_exp is built from training identities only)
//   Augmented: augmented identities (SPEC §5): G = G_id = the augmented feature, G_exp = Ḡ —
//              an augmented identity is a neutral face, and a neutral expression on the mean face
//              is the mean face itself.
enum class BatchSource { Train, Test, Augmented };

struct Batch {
  int size = 0;                 // B (the last batch of an epoch may be smaller)
  std::vector<float> G, G_id, G_exp;  // B × V × 9 each, normalised
  std::vector<int> index;       // B: mesh index (Train/Test) or augmented index (Augmented)
};

class BatchIterator {
 public:
  // batch_size ≥ 1. shuffle: a permutation per epoch drawn from (seed, epoch) only, so epoch e is
  // the same whether or not training was interrupted before it. Without shuffle: ascending order.
  BatchIterator(const PreparedData& data, BatchSource source, int batch_size, uint64_t seed, bool shuffle = true);

  void start_epoch(int epoch);
  bool next(Batch& batch);  // fills batch and returns true, or returns false at the end of the epoch
  int items() const { return int(items_.size()); }
  int batches_per_epoch() const { return (items() + batch_size_ - 1) / batch_size_; }

 private:
  const PreparedData& d_;
  BatchSource source_;
  int batch_size_;
  uint64_t seed_;
  bool shuffle_;
  std::vector<int> items_, order_;
  size_t pos_ = 0;
};

}  // namespace mg::data
