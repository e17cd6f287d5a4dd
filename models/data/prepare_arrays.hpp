#pragma once
// The arrays `prepare` computes before writing them (internal to prepare*.cpp). Shapes use
// M meshes, N identities, T expression targets, A augmented identities, V vertices.
#include <vector>

#include "models/data/dataset.hpp"
#include "models/data/prepare.hpp"

namespace mg::data {

struct PrepArrays {
  FaceDataset data;
  std::vector<int> train_ids, test_ids;  // identity indices, ascending
  // Expression labels held out (prepare --test-expressions, coma only), ascending: then every
  // identity is in train_ids and test_ids, and a mesh is test iff its label is one of these.
  std::vector<int> test_expressions;
  bool is_train_mesh(int k) const;
  mesh::Vertices reference;              // V × 3: mean neutral of the training identities (mm)
  std::vector<float> dr;                 // M × V × 9: G of every mesh
  std::vector<float> dr_exp;             // T × V × 9: G_exp targets
  std::vector<double> meshes_exp;        // T × V × 3: M_exp (mm)
  std::vector<int> exp_target_identity;  // T: −1 = built from all training identities; else the identity it comes from
  std::vector<int> mesh_exp_target;      // M: the target of each mesh
  std::vector<float> dr_mean;            // V × 9: Ḡ
  std::vector<float> dr_aug;             // A × V × 9
  std::vector<int> aug_sources;          // A × m
  std::vector<double> aug_coefficients;  // A × m
  int aug_m = 0;
  std::vector<double> norm_min, norm_max;  // V·9, training split only
  std::vector<std::string> stats_from;     // which arrays entered the statistics (for the manifest)
  std::vector<int32_t> front_face;         // K, ascending: the optional front-face mask (empty: none)
  int front_face_listed = 0;               // distinct indices in DATA/front_face.txt (before decimation)
};

// Writes every array and manifest.json into dir (the staging folder).
void write_prep(const std::string& dir, const PrepArrays& a, const PrepareOptions& o);

}  // namespace mg::data
