#include "models/infer/trained_model.hpp"

#include <filesystem>

#include "autograd/base/npy.hpp"
#include "layers/checkpoint.hpp"
#include "mesh/io.hpp"
#include "models/net/cheb_graph.hpp"
#include "models/train/feature_source.hpp"
#include "models/train/run_files.hpp"
#include "models/train/run_hierarchy.hpp"

namespace fs = std::filesystem;

namespace mg::model {

TrainedModel TrainedModel::open(const std::string& run, const std::string& checkpoint) {
  TrainedModel m;
  m.run_ = run;
  using namespace run_files;
  const std::string cfg_path = in_run(run, kConfig);
  if (!fs::exists(cfg_path))
    throw Error(msg(run, ": not a run directory (no ", kConfig, "; run meshgrad train first)"));
  m.cfg_ = load_config(cfg_path);
  mesh::Mesh ref = mesh::read_mesh(in_run(run, kReference));
  m.ref_V_ = ref.V;
  m.F_ = ref.F;
  const int64_t V = m.ref_V_.rows(), d = m.cfg_.model.feature_dim();
  m.norm_.min = read_npy<double>(in_run(run, kNormMin), {V, d}).data;
  m.norm_.max = read_npy<double>(in_run(run, kNormMax), {V, d}).data;
  m.dr_ref_ = std::make_shared<mesh::DrReference>(mesh::make_dr_reference(m.ref_V_, m.F_));
  m.dr_dec_ = std::make_shared<mesh::DrDecoder>(*m.dr_ref_);
  m.mean_ = m.features(m.ref_V_);  // Ḡ: the mean neutral is the reference (DR 0, or its positions)
  std::shared_ptr<const ComaGraphs<float>> coma;
  if (m.cfg_.model.variant == Variant::Coma)
    coma = ComaGraphs<float>::from(*run_hierarchy(run, m.cfg_.model, m.ref_V_, m.F_, /*build=*/false));
  m.net_ = std::make_shared<DrNet<float>>(m.cfg_.model, make_cheb_graph<float>(int(V), m.F_), m.cfg_.train, coma);
  const std::string ck = run + "/" + (checkpoint.empty() ? kFinal : checkpoint);
  if (!fs::exists(ck)) throw Error(msg(ck, ": no trained model in this run (train all stages first)"));
  nn::load_checkpoint<float>(ck, m.net_->store(), nullptr);
  return m;
}

void TrainedModel::check_topology(const mesh::Vertices& V, const mesh::Faces& F, const std::string& what) const {
  if (V.rows() != ref_V_.rows())
    throw Error(msg(what, ": ", V.rows(), " vertices, but the model's reference ", run_, "/reference.obj has ",
                    ref_V_.rows(), " (a mesh of another topology)"));
  if (F.rows() > 0 && F != F_)
    throw Error(msg(what, ": its faces differ from those of the model's reference ", run_,
                    "/reference.obj (a mesh of another topology)"));
}

std::vector<float> TrainedModel::features(const mesh::Vertices& V) const {
  std::vector<float> raw;
  if (cfg_.model.features == FeatureKind::DR) {
    mesh::Features g = mesh::dr_encode(*dr_ref_, V);
    raw.assign(g.data(), g.data() + g.size());
  } else {
    raw = raw_features(FeatureKind::Euclidean, V, ref_V_, F_);
  }
  std::vector<float> out(raw.size());
  norm_.normalise(raw.data(), out.data(), 1);
  return out;
}

mesh::Vertices TrainedModel::to_mesh(const float* row) const {
  const int64_t V = ref_V_.rows(), d = cfg_.model.feature_dim();
  std::vector<float> raw(size_t(V * d));
  norm_.denormalise(row, raw.data(), 1);
  if (cfg_.model.features == FeatureKind::DR)
    return dr_dec_->decode(data::PreparedData::to_features(raw.data(), int(V)));
  return Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>(raw.data(), V, 3).cast<double>();
}

ag::Tensor<float> TrainedModel::feature_batch(const std::vector<mesh::Vertices>& meshes) const {
  const int64_t V = ref_V_.rows(), d = cfg_.model.feature_dim(), B = int64_t(meshes.size());
  ag::Tensor<float> G({B, V, d});
  for (int64_t b = 0; b < B; ++b) {
    check_topology(meshes[size_t(b)], mesh::Faces(), msg("mesh ", b));
    auto f = features(meshes[size_t(b)]);
    std::copy(f.begin(), f.end(), G.data() + b * V * d);
  }
  return G;
}

std::vector<Codes> TrainedModel::codes_of(const ag::Tensor<float>& zi, const ag::Tensor<float>& ze) const {
  const int64_t B = zi.shape()[0], li = net_->latent_id(), le = net_->latent_exp();
  std::vector<Codes> out(static_cast<size_t>(B));
  for (int64_t b = 0; b < B; ++b) {
    out[size_t(b)].z_id.assign(zi.data() + b * li, zi.data() + (b + 1) * li);
    if (le) out[size_t(b)].z_exp.assign(ze.data() + b * le, ze.data() + (b + 1) * le);
  }
  return out;
}

std::vector<Codes> TrainedModel::encode(const std::vector<mesh::Vertices>& meshes) const {
  auto [zi, ze] = net_->encode(feature_batch(meshes));
  return codes_of(zi, ze);
}

Codes TrainedModel::encode(const mesh::Vertices& V) const { return encode(std::vector<mesh::Vertices>{V})[0]; }

Codes TrainedModel::fit(const mesh::Vertices& V, const FitOptions& opt) const {
  return fit(std::vector<mesh::Vertices>{V}, opt)[0];
}

std::vector<Codes> TrainedModel::fit(const std::vector<mesh::Vertices>& meshes, const FitOptions& opt) const {
  if (meshes.empty()) return {};
  const ag::Tensor<float> G = feature_batch(meshes);
  auto [z_id0, z_exp0] = net_->encode(G);
  if (opt.steps <= 0 || net_->is_autoencoder()) return codes_of(z_id0, z_exp0);
  const int64_t B = int64_t(meshes.size()), n = ref_V_.rows(), d = cfg_.model.feature_dim();
  ag::Tensor<float> mean({B, n, d});
  for (int64_t b = 0; b < B; ++b) std::copy(mean_.begin(), mean_.end(), mean.data() + b * n * d);
  std::pair<ag::Tensor<float>, ag::Tensor<float>> z;
  if (opt.loss == FitLoss::Features) {
    z = net_->fit_codes(G, z_id0, z_exp0, mean, opt.steps, opt.lr, opt.prior);
  } else {
    // The loss is on the mesh the codes are decoded to (to_mesh: the default refinement steps),
    // descending along the plain decode's gradient (mesh::dr_decode_positions). The decode is
    // centred on the reference centroid, so each target is its mesh moved there; Euclidean
    // features are the positions themselves.
    const bool dr = cfg_.model.features == FeatureKind::DR;
    const DecodedPositions<float> positions(dr ? dr_dec_ : nullptr, norm_.scale(), norm_.centre(),
                                            mesh::DecodeOptions().iterations);
    ag::Tensor<float> target({B, n, 3});
    for (int64_t b = 0; b < B; ++b) {
      const mesh::Vertices& V = meshes[size_t(b)];
      const Eigen::RowVector3d t =
          dr ? Eigen::RowVector3d(ref_V_.colwise().mean() - V.colwise().mean()) : Eigen::RowVector3d::Zero();
      Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>(target.data() + b * n * 3, n, 3) =
          (V.rowwise() + t).cast<float>();
    }
    auto target_var = ag::constant(target);
    z = net_->fit_codes(
        z_id0, z_exp0, mean, opt.steps, opt.lr,
        [&](const ag::Var<float>& G_hat) {
          return DrNet<float>::sum_of_means(ag::mean(ag::square(ag::sub(positions(G_hat), target_var))), B);
        },
        opt.prior);
  }
  return codes_of(z.first, z.second);
}

std::vector<mesh::Vertices> TrainedModel::decode_parts(const Codes& c) const {
  const int64_t V = ref_V_.rows(), d = cfg_.model.feature_dim(), li = net_->latent_id(), le = net_->latent_exp();
  if (int64_t(c.z_id.size()) != li || int64_t(c.z_exp.size()) != le)
    throw Error(msg("decode: codes of sizes ", c.z_id.size(), " / ", c.z_exp.size(), ", the model expects z_id ", li,
                    " and z_exp ", le));
  auto zi = ag::Tensor<float>::from({1, li}, c.z_id);
  ag::Tensor<float> ze = le ? ag::Tensor<float>::from({1, le}, c.z_exp) : ag::Tensor<float>();
  auto mean = ag::Tensor<float>::from({1, V, d}, mean_);
  auto p = net_->decode(zi, ze, mean);
  std::vector<mesh::Vertices> out{to_mesh(p.G_hat.data())};
  if (le) {
    out.push_back(to_mesh(p.G_id_hat.data()));
    out.push_back(to_mesh(p.G_exp_hat.data()));
  }
  return out;
}

mesh::Vertices TrainedModel::decode(const Codes& c) const { return decode_parts(c)[0]; }

mesh::Vertices TrainedModel::decode_identity(const Codes& c) const {
  if (net_->is_autoencoder()) throw Error("decode_identity: an autoencoder has no identity branch");
  return decode_parts(c)[1];
}

mesh::Vertices TrainedModel::decode_expression(const Codes& c) const {
  if (net_->is_autoencoder()) throw Error("decode_expression: an autoencoder has no expression branch");
  return decode_parts(c)[2];
}

}  // namespace mg::model
