#pragma once
// The full disentangling model (paper §3.2-§3.3 and Fig. 2, docs/model.md): identity branch, expression branch and
// fusion network in ONE nn::ParamStore ("id.*", "exp.*", "fusion.*"), and the losses of each
// training stage. The "branch_vae" variant is one branch ("ae.*") on the whole face, target = input;
// the "coma" variant is COMA's autoencoder ("ae.*", models/net/coma.hpp) on the mesh hierarchy.
// Without fusion (ablation), G = Ḡ + D_id + D_exp: in un-normalised units g = u_id + u_exp − ū;
// since the min–max map n = (u − lo)/s − 0.9 is affine with the same lo, s for all three, this is
// exactly n = n_id + n_exp − n̄ in normalised units, which is what reconstruct() computes. With
// fusion the same composite is the fusion net's skip term, F(G_cat) = tanh(...) + Ĝ_id + Ĝ_exp − Ḡ.
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>

#include "layers/adam.hpp"
#include "layers/losses.hpp"
#include "models/net/branch.hpp"
#include "models/net/coma.hpp"
#include "models/net/decoded_positions.hpp"
#include "models/net/fusion.hpp"
#include "models/net/model_config.hpp"

namespace mg::model {

// One batch, normalised features. eps_* [B, latent] are the VAE noise; empty -> z = mu.
template <typename T>
struct Batch {
  Tensor<T> G, G_id, G_exp;  // [B, V, d]: G_ori, and the triplet's targets (G_exp unused by the id stage)
  Tensor<T> eps_id, eps_exp;
};

// Every term of eq. (3)-(6) a stage uses (the others undefined), and L_total, the stage objective.
// L_vertices: the stage's vertex term (docs/model.md "Vertex loss"), defined when its weight is > 0.
template <typename T>
struct Losses {
  Var<T> L_id, L_id_kld, L_exp, L_exp_kld, L_rec, L_dis, L_vertices, L_total;
};

template <typename T>
class DrNet {
 public:
  // graph: the scaled Laplacian of the reference; V its vertex count. coma: the reference's mesh
  // hierarchy, which the coma variant needs (and no other uses).
  DrNet(const ModelConfig& cfg, std::shared_ptr<const nn::ChebGraph<T>> graph, const TrainConfig& train = {},
        std::shared_ptr<const ComaGraphs<T>> coma = nullptr)
      : cfg_(cfg), alpha_id_(train.alpha_id_kld), alpha_exp_(train.alpha_exp_kld) {
    for (const auto& [name, sc] : train.stages)
      if (sc.vertex_loss > 0) vertex_weight_[stage_from_name(name)] = sc.vertex_loss;
    ag::Rng rng(cfg.init_seed);
    const int64_t V = graph->vertices(), d = cfg.feature_dim();
    BranchShape s;
    s.V = V;
    s.d = d;
    s.channels = cfg.enc_channels;
    s.hidden = cfg.hidden;
    s.K = cfg.cheb_order;
    if (cfg.variant == Variant::Coma) {
      if (coma && coma->vertices(0) != V)
        throw Error(msg("DrNet: the mesh hierarchy's finest level has ", coma->vertices(0), " vertices, the graph ", V));
      coma_ = Coma<T>(store_, "ae", std::move(coma), d, cfg.coma_filters, cfg.cheb_order, cfg.latent_ae, rng);
      return;
    }
    if (cfg.variant == Variant::BranchVae) {
      s.bottleneck = cfg.id_bottleneck;
      s.latent = cfg.latent_ae;
      id_ = Branch<T>(store_, "ae", graph, s, rng);
      return;
    }
    s.bottleneck = cfg.id_bottleneck;
    s.latent = cfg.latent_id;
    id_ = Branch<T>(store_, "id", graph, s, rng);
    s.bottleneck = cfg.exp_bottleneck;
    s.bottleneck_tanh = true;
    s.latent = cfg.latent_exp;
    exp_ = Branch<T>(store_, "exp", graph, s, rng);
    if (cfg.fusion)
      fusion_ = Fusion<T>(store_, "fusion", graph, d, cfg.fusion_pre, cfg.fusion_residual, cfg.fusion_post,
                          cfg.cheb_order, rng);
  }

  // L1 terms in the features' own units (DR units, or mm for Euclidean features) instead of the
  // normalised ones: scale [V·d] = half_range / 0.9 of the normalisation, as the authors' losses
  // multiply by (max − min) / 1.8 (docs/model.md "Loss units"). Empty: normalised units.
  void set_loss_scale(Tensor<T> scale) {
    if (scale.numel() == 0) throw Error("DrNet::set_loss_scale: empty scale");
    scale.reshape_inplace({scale.numel()});
    loss_scale_ = std::move(scale);
  }
  bool loss_scaled() const { return loss_scale_.numel() != 0; }

  // The map to vertex positions that the stages' vertex terms decode through (a stage with
  // "vertex_loss" > 0 needs it; TrainConfig gives the weights).
  void set_positions(std::shared_ptr<const DecodedPositions<T>> p) { positions_ = std::move(p); }
  const DecodedPositions<T>* positions() const { return positions_.get(); }
  double vertex_weight(Stage s) const {
    auto it = vertex_weight_.find(s);
    return it == vertex_weight_.end() ? 0.0 : it->second;
  }
  bool vertex_loss() const { return !vertex_weight_.empty(); }

  nn::ParamStore<T>& store() { return store_; }
  const ModelConfig& config() const { return cfg_; }
  bool is_autoencoder() const { return cfg_.autoencoder(); }  // branch_vae or coma: one whole-face autoencoder
  bool is_coma() const { return cfg_.variant == Variant::Coma; }
  const Branch<T>& id_branch() const { return id_; }  // the "ae" branch for branch_vae
  const Branch<T>& exp_branch() const { return exp_; }
  int latent_id() const { return is_autoencoder() ? cfg_.latent_ae : cfg_.latent_id; }
  int latent_exp() const { return is_autoencoder() ? 0 : cfg_.latent_exp; }

  // Ĝ = F(G_cat) with fusion, else Ĝ_id + Ĝ_exp − Ḡ (see the file comment). mean_face [B, V, d].
  Var<T> reconstruct(const Var<T>& G_id_hat, const Var<T>& G_exp_hat, const Tensor<T>& mean_face) const {
    if (cfg_.fusion) return fusion_(G_id_hat, G_exp_hat, mean_face);
    return ag::sub(ag::add(G_id_hat, G_exp_hat), ag::constant(mean_face));
  }

  // The stage objective. mean_face: Ḡ repeated to [B, V, d] (the L_dis target).
  Losses<T> losses(Stage stage, const Batch<T>& b, const Tensor<T>& mean_face) const {
    Losses<T> L;
    auto G = ag::constant(b.G);
    auto z_of = [](const Encoded<T>& e, const Tensor<T>& eps) {
      return eps.numel() ? Branch<T>::sample(e, eps) : e.mu;
    };
    switch (stage) {
      case Stage::AE: {  // branch_vae: L_rec = ||D(E(G)) - G||_1 + alpha KL; COMA: L_rec alone
        if (!is_autoencoder()) throw Error("stage ae belongs to the branch_vae and coma variants");
        if (is_coma()) {
          auto G_hat = coma_.decode(coma_.encode(G));
          L.L_rec = l1(G_hat, G);
          L.L_total = L.L_rec;
          return L;
        }
        auto e = id_.encode(G);
        auto G_hat = id_.decode(z_of(e, b.eps_id));
        L.L_rec = l1(G_hat, G);
        L.L_id_kld = nn::gaussian_kl(e.mu, e.logvar);
        L.L_total = ag::add(L.L_rec, ag::scale(L.L_id_kld, T(alpha_id_)));
        add_vertices(stage, L, {{G_hat, &b.G}});
        return L;
      }
      case Stage::Id: {  // eq. (3): L_id + alpha_id L_id_kld
        auto e = id_.encode(G);
        auto G_id_hat = id_.decode(z_of(e, b.eps_id));
        L.L_id = l1(G_id_hat, ag::constant(b.G_id));
        L.L_id_kld = nn::gaussian_kl(e.mu, e.logvar);
        L.L_total = ag::add(L.L_id, ag::scale(L.L_id_kld, T(alpha_id_)));
        add_vertices(stage, L, {{G_id_hat, &b.G_id}});
        return L;
      }
      case Stage::Exp: {
        auto e = exp_.encode(G);
        auto G_exp_hat = exp_.decode(z_of(e, b.eps_exp));
        L.L_exp = l1(G_exp_hat, ag::constant(b.G_exp));
        L.L_exp_kld = nn::gaussian_kl(e.mu, e.logvar);
        L.L_total = ag::add(L.L_exp, ag::scale(L.L_exp_kld, T(alpha_exp_)));
        add_vertices(stage, L, {{G_exp_hat, &b.G_exp}});
        return L;
      }
      case Stage::Fusion: {  // eq. (4) on the frozen branches' outputs (decoded from mu)
        if (!cfg_.fusion) throw Error("stage fusion: this model has no fusion network");
        Tensor<T> id_hat, exp_hat;
        {
          ag::NoGrad ng;
          id_hat = id_.decode(id_.encode(G).mu).value().clone();
          exp_hat = exp_.decode(exp_.encode(G).mu).value().clone();
        }
        auto G_hat = fusion_(ag::constant(id_hat), ag::constant(exp_hat), mean_face);
        L.L_rec = l1(G_hat, G);
        L.L_total = L.L_rec;
        add_vertices(stage, L, {{G_hat, &b.G}});
        return L;
      }
      case Stage::E2E: {  // eq. (6)
        auto e_id = id_.encode(G), e_exp = exp_.encode(G);
        auto G_id_hat = id_.decode(z_of(e_id, b.eps_id));      // D_id(z_id)
        auto G_exp_hat = exp_.decode(z_of(e_exp, b.eps_exp));  // D_exp(z_exp)
        L.L_id = l1(G_id_hat, ag::constant(b.G_id));
        L.L_exp = l1(G_exp_hat, ag::constant(b.G_exp));
        L.L_id_kld = nn::gaussian_kl(e_id.mu, e_id.logvar);
        L.L_exp_kld = nn::gaussian_kl(e_exp.mu, e_exp.logvar);
        auto G_hat = reconstruct(G_id_hat, G_exp_hat, mean_face);
        L.L_rec = l1(G_hat, G);
        // eq. (5): the expression branch sees no expression in Ĝ_id, the identity branch no identity in Ĝ_exp.
        auto Gbar = ag::constant(mean_face);
        L.L_dis =
            ag::add(l1(exp_.decode(exp_.encode(G_id_hat).mu), Gbar), l1(id_.decode(id_.encode(G_exp_hat).mu), Gbar));
        L.L_total = ag::add(ag::add(ag::add(L.L_rec, L.L_dis), ag::add(L.L_id, L.L_exp)),
                            ag::add(ag::scale(L.L_id_kld, T(alpha_id_)), ag::scale(L.L_exp_kld, T(alpha_exp_))));
        add_vertices(stage, L, {{G_id_hat, &b.G_id}, {G_exp_hat, &b.G_exp}, {G_hat, &b.G}});
        return L;
      }
    }
    throw Error("losses: unknown stage");
  }

  // Inference (no tape): everything decoded from mu. G [B, V, d], mean_face [B, V, d].
  struct Prediction {
    Tensor<T> G_id_hat, G_exp_hat, G_hat;  // D_id(z_id), D_exp(z_exp), the reconstruction (autoencoders: G_hat only)
    Tensor<T> dis_exp, dis_id;             // D_exp(E_exp(Ĝ_id)), D_id(E_id(Ĝ_exp)) of eq. (5), when asked
  };
  Prediction predict(const Tensor<T>& G, const Tensor<T>& mean_face, bool with_dis = false) const {
    ag::NoGrad ng;
    Prediction p;
    auto x = ag::constant(G);
    if (is_autoencoder()) {
      p.G_hat = ae_decode(ae_encode(x)).value().clone();
      return p;
    }
    auto id_hat = id_.decode(id_.encode(x).mu), exp_hat = exp_.decode(exp_.encode(x).mu);
    p.G_id_hat = id_hat.value().clone();
    p.G_exp_hat = exp_hat.value().clone();
    p.G_hat = reconstruct(id_hat, exp_hat, mean_face).value().clone();
    if (with_dis) {
      p.dis_exp = exp_.decode(exp_.encode(id_hat).mu).value().clone();
      p.dis_id = id_.decode(id_.encode(exp_hat).mu).value().clone();
    }
    return p;
  }

  // z_id, z_exp = mu of each encoder ([B, latent] each; z_exp empty for the autoencoders).
  std::pair<Tensor<T>, Tensor<T>> encode(const Tensor<T>& G) const {
    ag::NoGrad ng;
    auto x = ag::constant(G);
    if (is_autoencoder()) return {ae_encode(x).value().clone(), Tensor<T>()};
    Tensor<T> zi = id_.encode(x).mu.value().clone();
    return {zi, exp_.encode(x).mu.value().clone()};
  }

  // Codes fitted by analysis by synthesis (as ALS fits the bilinear model's weights to each mesh),
  // B meshes at once: from z_id0, z_exp0 [B, latent], `steps` Adam steps of learning rate lr on
  // loss(Ĝ), Ĝ = reconstruct(D_id(z_id), D_exp(z_exp)) [B, V, d], the network's parameters fixed
  // (their gradients are left in the store's arena, which inference never reads). loss must be the
  // SUM over the batch of each mesh's own loss (sum_of_means), and prior > 0 adds each mesh's
  // prior · (mean (z_id − z_id0)² + mean (z_exp − z_exp0)²), so mesh b's gradient is the one it
  // has alone and Adam, elementwise, moves its codes as a one-mesh fit does: only the rounding of
  // the GEMMs, which block rows by the batch's size, differs. Disentangled variant only.
  using ReconstructionLoss = std::function<Var<T>(const Var<T>& G_hat)>;
  std::pair<Tensor<T>, Tensor<T>> fit_codes(const Tensor<T>& z_id0, const Tensor<T>& z_exp0, const Tensor<T>& mean_face,
                                            int steps, double lr, const ReconstructionLoss& loss,
                                            double prior = 0) const {
    if (is_autoencoder()) throw Error("fit_codes: an autoencoder has no identity and expression codes");
    const int64_t B = z_id0.shape().empty() ? 0 : z_id0.shape()[0];
    if (z_id0.shape().size() != 2 || z_exp0.shape().size() != 2 || z_exp0.shape()[0] != B ||
        mean_face.shape().empty() || mean_face.shape()[0] != B || B == 0)
      throw Error(msg("fit_codes: codes ", ag::shape_str(z_id0.shape()), " and ", ag::shape_str(z_exp0.shape()),
                      ", mean face ", ag::shape_str(mean_face.shape()), ": expected [B, latent] twice and [B, V, d]"));
    nn::ParamStore<T> codes;
    codes.add("z.id", z_id0.clone());
    codes.add("z.exp", z_exp0.clone());
    nn::AdamConfig ac;
    ac.lr = lr;
    nn::Adam<T> adam(codes, ac);
    for (int s = 0; s < steps; ++s) {
      codes.zero_grad();
      Var<T> L = loss(reconstruct(id_.decode(codes.var("z.id")), exp_.decode(codes.var("z.exp")), mean_face));
      if (prior > 0) {
        auto sq = [&](const char* name, const Tensor<T>& z0) {
          return sum_of_means(ag::mean(ag::square(ag::sub(codes.var(name), ag::constant(z0)))), B);
        };
        L = ag::add(L, ag::scale(ag::add(sq("z.id", z_id0), sq("z.exp", z_exp0)), T(prior)));
      }
      ag::backward(L);
      adam.step();
    }
    return {codes.var("z.id").value().clone(), codes.var("z.exp").value().clone()};
  }
  // The same with the stage losses' L1 to the features G [B, V, d], each mesh's mean L1 summed.
  std::pair<Tensor<T>, Tensor<T>> fit_codes(const Tensor<T>& G, const Tensor<T>& z_id0, const Tensor<T>& z_exp0,
                                            const Tensor<T>& mean_face, int steps, double lr, double prior = 0) const {
    auto target = ag::constant(G);
    const int64_t B = G.shape().empty() ? 0 : G.shape()[0];
    return fit_codes(
        z_id0, z_exp0, mean_face, steps, lr, [&](const Var<T>& G_hat) { return sum_of_means(l1(G_hat, target), B); },
        prior);
  }
  // Σ_b of each mesh's mean from the mean over a batch of B meshes of one size: B · the mean. Its
  // gradient is the one-mesh mean's bit for bit (the mean's backward rounds B / (B·n) as 1 / n).
  static Var<T> sum_of_means(const Var<T>& batch_mean, int64_t B) { return ag::scale(batch_mean, T(B)); }

  // Codes -> Ĝ (the full face through fusion), Ĝ_id, Ĝ_exp. mean_face [B, V, d].
  Prediction decode(const Tensor<T>& z_id, const Tensor<T>& z_exp, const Tensor<T>& mean_face) const {
    ag::NoGrad ng;
    Prediction p;
    if (is_autoencoder()) {
      p.G_hat = ae_decode(ag::constant(z_id)).value().clone();
      return p;
    }
    auto id_hat = id_.decode(ag::constant(z_id));
    auto exp_hat = exp_.decode(ag::constant(z_exp));
    p.G_id_hat = id_hat.value().clone();
    p.G_exp_hat = exp_hat.value().clone();
    p.G_hat = reconstruct(id_hat, exp_hat, mean_face).value().clone();
    return p;
  }

  // Parameter-name prefix trained by a stage (Adam::set_trainable); "" = everything. The id, exp
  // and fusion stages each train the module of their own name.
  static std::string trainable_prefix(Stage s) {
    const bool one_module = s == Stage::Id || s == Stage::Exp || s == Stage::Fusion;
    return one_module ? std::string(stage_name(s)) + "." : "";
  }

 private:
  // The whole-face autoencoder's code (mu for branch_vae) and decode.
  Var<T> ae_encode(const Var<T>& x) const { return is_coma() ? coma_.encode(x) : id_.encode(x).mu; }
  Var<T> ae_decode(const Var<T>& z) const { return is_coma() ? coma_.decode(z) : id_.decode(z); }

  // The vertex twin of a stage's reconstruction terms (docs/model.md "Vertex loss"): L_vertices =
  // Σ over (prediction, target) of mean |p(Ĝ) − p(G)| on the decoded positions (mm for mm data),
  // and L_total += vertex_loss · L_vertices. Nothing when the stage's weight is 0.
  void add_vertices(Stage stage, Losses<T>& L, std::initializer_list<std::pair<Var<T>, const Tensor<T>*>> terms) const {
    const double w = vertex_weight(stage);
    if (w == 0) return;
    if (!positions_)
      throw Error(msg("stage ", stage_name(stage), ": train.stages.", stage_name(stage),
                      ".vertex_loss needs the map to vertex positions (DrNet::set_positions)"));
    for (const auto& [pred, target] : terms) {
      auto term = positions_->l1(pred, *target);
      L.L_vertices = L.L_vertices.defined() ? ag::add(L.L_vertices, term) : term;
    }
    L.L_total = ag::add(L.L_total, ag::scale(L.L_vertices, T(w)));
  }

  // l1_loss scales the last dim, so a mesh's V x d features become one row of the scaled L1.
  Var<T> l1(const Var<T>& pred, const Var<T>& target) const {
    if (!loss_scaled()) return nn::l1(pred, target);
    const int64_t n = loss_scale_.numel();
    return ag::l1_loss(ag::reshape(pred, {-1, n}), ag::reshape(target, {-1, n}), loss_scale_);
  }

  ModelConfig cfg_;
  std::map<Stage, double> vertex_weight_;  // stages with "vertex_loss" > 0
  std::shared_ptr<const DecodedPositions<T>> positions_;
  Tensor<T> loss_scale_;  // [V * d], or empty for the L1 in normalised units
  double alpha_id_, alpha_exp_;
  nn::ParamStore<T> store_;
  Branch<T> id_, exp_;
  Fusion<T> fusion_;
  Coma<T> coma_;
};

}  // namespace mg::model
