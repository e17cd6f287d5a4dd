#pragma once
// Reading a prepared dataset (PREP, written by `meshgrad prepare`, format in docs/data.md) for
// training and evaluation. Training never re-reads mesh files: everything comes from the .npy
// arrays listed in PREP/manifest.json.
//
//   auto prep = mg::data::PreparedData::open("PREP");          // validates the manifest
//   const float* g = prep.G(k);                                // raw DR features of mesh k, V × 9
//   prep.normalisation().normalise(g, out, 1);                 // -> [−0.9, 0.9] per dimension
//
// Features (G, G_id, G_exp, Ḡ, augmented G) are stored un-normalised (float32, #V by 9 each, the
// order of docs/dr.md). Training (models/train/train_stage.hpp) normalises them with the
// training-split min/max (docs/data.md "Loader") and batches and shuffles them.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "autograd/base/error.hpp"
#include "mesh/types.hpp"

namespace mg::data {

// Per-dimension min–max normalisation over the V·d feature dimensions (docs/data.md "Loader"):
//   x̂ = (x − centre) / half_range · 0.9,  centre = (max + min)/2, half_range = (max − min)/2.
// A dimension with max − min < 1e-12 (constant over the training data, e.g. on a fixed boundary)
// gets half_range = 1, so it maps to x − centre instead of dividing by zero. Every user of the
// map (training, inference, losses in raw units) goes through these members.
struct Normalisation {
  std::vector<double> min, max;  // V·d each, from the training split only (manifest "statistics")
  double centre(size_t d) const { return 0.5 * (max[d] + min[d]); }
  double half_range(size_t d) const {
    const double h = 0.5 * (max[d] - min[d]);
    return h < 0.5e-12 ? 1.0 : h;
  }
  void normalise(const float* x, float* out, int64_t rows) const;    // rows × V·d values
  void denormalise(const float* x, float* out, int64_t rows) const;  // the inverse
  // V·d each, for a map written as ops (x = x̂ · scale + centre): the un-normalised units per
  // normalised unit (half_range/0.9, also the weights of losses in raw units) and the centre.
  std::vector<float> scale() const;
  std::vector<float> centre() const;
};

class PreparedData {
 public:
  // Reads and checks PREP/manifest.json and every array it names (missing key, missing file,
  // wrong dtype or shape -> mg::Error naming the file and the key). Loads the arrays into memory.
  static PreparedData open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const std::string& layout() const { return layout_; }  // "fwh" or "coma"
  int vertices() const { return n_vertices_; }           // V
  int meshes() const { return n_meshes_; }               // every mesh of the dataset (train + test)
  int identities() const { return int(identity_names_.size()); }
  int expressions() const { return int(expression_names_.size()); }
  int augmented() const { return n_aug_; }
  int expression_targets() const { return n_targets_; }  // fwh: = expressions(); coma: = meshes()
  const std::vector<std::string>& identity_names() const { return identity_names_; }
  const std::vector<std::string>& expression_names() const { return expression_names_; }

  // Split (docs/data.md, `meshgrad prepare` step 2): identity indices, ascending; meshes of those
  // identities, ascending. With an expression split (prepare --test-expressions) every identity is
  // in both lists and the test meshes are those of the held-out expressions.
  const std::vector<int>& train_identities() const { return train_ids_; }
  const std::vector<int>& test_identities() const { return test_ids_; }
  const std::vector<int>& train_meshes() const { return train_meshes_; }
  const std::vector<int>& test_meshes() const { return test_meshes_; }
  bool is_test_identity(int identity) const;
  bool is_test_mesh(int k) const;
  const std::vector<int>& test_expressions() const { return test_expressions_; }  // held-out labels; empty: identity split
  // A copy whose test split is `ids` (valid identity indices; sorted here), the training split,
  // normalisation and targets unchanged: `eval --identities train` evaluates on identities the
  // network was trained on, a diagnostic of fit against generalisation (docs/evaluation.md).
  PreparedData with_test_identities(std::vector<int> ids) const {
    std::sort(ids.begin(), ids.end());
    for (int i : ids)
      if (i < 0 || i >= identities()) throw Error(msg(dir_, ": identity index ", i, " out of range"));
    if (!test_expressions_.empty())
      throw UsageError(msg(dir_, ": an expression split (prepare --test-expressions) trains on every identity; "
                                 "its test meshes are the held-out expressions"));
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
  const mesh::Vertices& reference() const { return reference_; }                                        // #V by 3
  const mesh::Faces& faces() const { return faces_; }                                                   // #F by 3
  mesh::Vertices mesh(int k) const;                                                                     // M: #V by 3
  mesh::Vertices identity_mesh_vertices(int k) const { return mesh(identity_mesh(mesh_identity(k))); }  // M_id
  mesh::Vertices exp_mesh(int target) const;  // M_exp of an expression target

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
  std::vector<int> train_ids_, test_ids_, train_meshes_, test_meshes_, test_expressions_;
  std::vector<int> mesh_identity_, mesh_expression_, identity_mesh_, mesh_exp_target_, front_face_;
  mesh::Vertices reference_;
  mesh::Faces faces_;
  std::vector<double> meshes_, meshes_exp_;  // (meshes, V, 3), (targets, V, 3)
  std::vector<float> dr_, dr_exp_, dr_mean_, dr_aug_;
  Normalisation norm_;
};

}  // namespace mg::data
