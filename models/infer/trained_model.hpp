#pragma once
// A trained model opened from its run directory (train.hpp lists the files), for transfer,
// interpolation, encode/decode and evaluation: meshes in, meshes out, in millimetres.
//   auto m = TrainedModel::open("RUN");
//   Codes c = m.encode(V);                       // z_id, z_exp = mu of each encoder
//   mesh::Vertices full = m.decode(c);           // through fusion (or Ḡ + D_id + D_exp) and DR decode
//   mesh::Vertices id = m.decode_identity(c);    // D_id(z_id) alone: the identity mesh M_id
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mesh/dr_decode.hpp"
#include "models/net/dr_net.hpp"
#include "models/data/loader.hpp"

namespace mg::model {

struct Codes {
  std::vector<float> z_id, z_exp;  // latent_id and latent_exp values (autoencoders: z_id only)
};

class TrainedModel {
 public:
  // checkpoint: a file inside RUN to load instead of RUN/final.safetensors (e.g. "id/best.safetensors").
  static TrainedModel open(const std::string& run, const std::string& checkpoint = "");

  const Config& config() const { return cfg_; }
  const mesh::Vertices& reference() const { return ref_V_; }
  const mesh::Faces& faces() const { return F_; }
  int vertices() const { return int(ref_V_.rows()); }
  const DrNet<float>& net() const { return *net_; }

  // Throws mg::Error naming `what` (a file) and the run's reference when V has another vertex count
  // or F (if non-empty) other faces.
  void check_topology(const mesh::Vertices& V, const mesh::Faces& F, const std::string& what) const;

  Codes encode(const mesh::Vertices& V) const;
  std::vector<Codes> encode(const std::vector<mesh::Vertices>& meshes) const;  // batched
  // The encoder's codes refined by opt.steps Adam steps (opt.lr) to reconstruct V (DrNet::fit_codes),
  // on the stage losses' L1 to V's features, or on the mean squared vertex distance of the decoded
  // mesh to V (translation removed), the least-squares objective that ALS fits the bilinear model
  // by. DR models measure it on decode(c), the default decode, descending along the plain decode's
  // gradient (mesh/dr_decode_op.hpp).
  Codes fit(const mesh::Vertices& V, const FitOptions& opt) const;
  // The same for every mesh at once, one Adam over codes [B, latent] on the sum of the meshes' own
  // losses (DrNet::fit_codes): each mesh's codes are its one-mesh fit's up to the rounding of GEMMs
  // of B rows. The one-mesh fit is this with B = 1. Throws mg::Error naming the index of a mesh of
  // another topology; no meshes give no codes.
  std::vector<Codes> fit(const std::vector<mesh::Vertices>& meshes, const FitOptions& opt) const;
  mesh::Vertices decode(const Codes& c) const;
  mesh::Vertices decode_identity(const Codes& c) const;    // Ĝ_id -> mesh
  mesh::Vertices decode_expression(const Codes& c) const;  // Ĝ_exp -> mesh
  mesh::Vertices reconstruct(const mesh::Vertices& V) const { return decode(encode(V)); }

  // Normalised features of a mesh (V·d) and a normalised feature row back to a mesh.
  std::vector<float> features(const mesh::Vertices& V) const;
  mesh::Vertices to_mesh(const float* normalised_row) const;

 private:
  std::vector<mesh::Vertices> decode_parts(const Codes& c) const;                    // full, identity, expression
  ag::Tensor<float> feature_batch(const std::vector<mesh::Vertices>& meshes) const;  // [B, V, d], topology checked
  std::vector<Codes> codes_of(const ag::Tensor<float>& z_id, const ag::Tensor<float>& z_exp) const;  // rows
  Config cfg_;
  std::string run_;
  mesh::Vertices ref_V_;
  mesh::Faces F_;
  data::Normalisation norm_;
  std::vector<float> mean_;  // Ḡ normalised
  std::shared_ptr<DrNet<float>> net_;
  std::shared_ptr<mesh::DrReference> dr_ref_;
  std::shared_ptr<mesh::DrDecoder> dr_dec_;
};

}  // namespace mg::model
