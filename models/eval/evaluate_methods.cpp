// The methods of Table 1 on the test meshes: trained runs and the baselines (docs/baselines.md, docs/evaluation.md).
#include <algorithm>
#include <filesystem>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include "autograd/base/error.hpp"
#include "autograd/base/json_file.hpp"
#include "models/baselines/bilinear_model.hpp"
#include "models/baselines/flame_model.hpp"
#include "models/eval/evaluate.hpp"
#include "models/infer/latent_ops.hpp"
#include "models/baselines/linear_model.hpp"
#include "models/baselines/pca_model.hpp"
#include "models/train/run_files.hpp"
#include "models/train/train.hpp"
#include "models/infer/trained_model.hpp"

namespace fs = std::filesystem;

namespace mg::eval {

mesh::Vertices centred(const mesh::Vertices& V) {
  mesh::Vertices out = V;
  out.rowwise() -= V.colwise().mean();
  return out;
}

namespace {

void require_run(const std::string& run) {
  if (!fs::is_directory(run)) throw Error(msg("--run ", run, ": no such directory"));
  if (!fs::exists(model::run_files::in_run(run, model::run_files::kConfig)))
    throw Error(
        msg("--run ", run, ": not a run directory (no ", model::run_files::kConfig, "; run meshgrad train first)"));
}

// Test meshes per batched fit of codes: the fastest of those measured (bench/README.md, "Fitting
// codes in batches").
constexpr size_t kFitChunk = 32;

Eigen::VectorXd flat(const mesh::Vertices& V) { return Eigen::Map<const Eigen::VectorXd>(V.data(), V.size()); }

mesh::Vertices unflat(const Eigen::VectorXd& x) { return Eigen::Map<const mesh::Vertices>(x.data(), x.size() / 3, 3); }

}  // namespace

Eigen::MatrixXd training_tensor(const data::PreparedData& prep, const std::vector<int>& ids) {
  const int V = prep.vertices();
  if (prep.grid()) {
    const int E = prep.expressions();
    Eigen::MatrixXd T(3 * V, int(ids.size()) * E);
    for (size_t i = 0; i < ids.size(); ++i)
      for (int j = 0; j < E; ++j) T.col(int(i) * E + j) = flat(prep.mesh(ids[i] * E + j));
    return T;
  }
  // No grid (coma): identity i's columns are its neutral (M_id, column 0 as the baselines expect)
  // and then its other training meshes in PREP order, the same number for every identity (synth's
  // sequences; real COMA subjects differ in frame counts, and are refused naming two).
  std::vector<std::vector<int>> slots(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) {
    slots[i].push_back(prep.identity_mesh(ids[i]));
    for (int k : prep.train_meshes())
      if (prep.mesh_identity(k) == ids[i] && k != slots[i][0]) slots[i].push_back(k);
    if (slots[i].size() != slots[0].size())
      throw Error(msg(prep.dir(), ": the baselines need as many training meshes of each identity, but ",
                      prep.identity_names()[size_t(ids[0])], " has ", slots[0].size(), " and ",
                      prep.identity_names()[size_t(ids[i])], " has ", slots[i].size()));
  }
  const int E = ids.empty() ? 0 : int(slots[0].size());
  Eigen::MatrixXd T(3 * V, int(ids.size()) * E);
  for (size_t i = 0; i < ids.size(); ++i)
    for (int j = 0; j < E; ++j) T.col(int(i) * E + j) = flat(prep.mesh(slots[i][size_t(j)]));
  return T;
}

int tensor_expressions(const Eigen::MatrixXd& T, size_t n) { return n ? int(T.cols() / Eigen::Index(n)) : 0; }

std::vector<int> baseline_identities(const data::PreparedData& prep, double validation_fraction) {
  const auto& train = prep.train_identities();
  // An expression split holds out expressions, not identities, for validation: every identity trains.
  const std::vector<int> val = model::validation_split(prep, validation_fraction).identities;
  std::vector<int> out;
  for (int i : train)
    if (std::find(val.begin(), val.end(), i) == val.end()) out.push_back(i);
  return out;
}

std::string recorded_prep(const std::string& run) {
  require_run(run);
  const std::string path = model::run_files::in_run(run, model::run_files::kRecord);
  if (fs::exists(path)) {
    auto j = read_json_file(path, "the run's record of its prepared data, as meshgrad train writes it");
    if (j.contains("prep") && j["prep"].is_string()) return j["prep"].get<std::string>();
  }
  throw UsageError(msg("eval: ", run, " does not record the prepared data it was trained on (no \"prep\" in ", path,
                       "); pass --prep PREP"));
}

std::string run_label(const std::string& run) {
  require_run(run);
  const model::Config c = model::load_config(model::run_files::in_run(run, model::run_files::kConfig));
  if (c.model.variant == model::Variant::Coma) return "MeshAE (COMA)";
  if (c.model.variant == model::Variant::BranchVae) return "One-branch VAE";
  const bool dr = c.model.features == model::FeatureKind::DR;
  if (dr && c.model.fusion) return "Ours";
  if (dr) return "Ours w/o fusion";
  if (c.model.fusion) return "Ours w/o DR";
  return "Ours w/o DR & fusion";
}

MethodOutputs network_outputs(const std::string& run, const data::PreparedData& prep, const model::FitOptions& fit) {
  MethodOutputs m;
  m.label = run_label(run);
  const char* fit_loss = fit.loss == model::FitLoss::Vertices ? "vertices" : "features";
  if (fit.steps > 0)
    m.label += msg(" (codes fitted to the ", fit_loss, ", ", fit.steps, " steps",
                   fit.prior > 0 ? msg(", prior ", fit.prior) : std::string(), ")");
  m.kind = "network";
  m.source = run;
  auto net = std::make_shared<model::TrainedModel>(model::TrainedModel::open(run));
  m.config = model::to_json(net->config());
  if (fit.steps > 0) m.config["fit"] = {{"steps", fit.steps}, {"lr", fit.lr}, {"loss", fit_loss}, {"prior", fit.prior}};
  m.decomposes = !net->config().model.autoencoder();
  if (net->vertices() != prep.vertices())
    throw Error(msg("--run ", run, ": the model has ", net->vertices(), " vertices, the prepared data ", prep.dir(),
                    " has ", prep.vertices()));
  // Fitted codes come from one batched fit per chunk of test meshes (TrainedModel::fit), so the
  // decoders' and the fusion net's GEMMs run over the chunk's rows. The chunk is a constant, not
  // the thread count, so the numbers do not depend on the machine's cores. The encoder row encodes
  // one mesh at a time: one forward each, cheap beside a fit, and its numbers independent of the chunk.
  const std::vector<int>& test = prep.test_meshes();
  std::vector<model::Codes> codes;
  for (size_t first = 0; first < test.size(); first += kFitChunk) {
    std::vector<mesh::Vertices> chunk;
    for (size_t i = first; i < std::min(test.size(), first + kFitChunk); ++i) chunk.push_back(prep.mesh(test[i]));
    if (fit.steps <= 0) {
      for (const mesh::Vertices& V : chunk) codes.push_back(net->encode(V));
      continue;
    }
    for (model::Codes& c : net->fit(chunk, fit)) codes.push_back(std::move(c));
  }
  for (const model::Codes& c : codes) {
    m.full.push_back(centred(net->decode(c)));
    if (m.decomposes) {
      m.identity.push_back(centred(net->decode_identity(c)));
      m.expression.push_back(centred(net->decode_expression(c)));
    }
  }
  if (m.decomposes)
    m.transfer = [net](const mesh::Vertices& s, const mesh::Vertices& t) {
      return centred(model::transfer_expression(*net, s, t));
    };
  return m;
}

namespace {

// A linear face model as eval uses it: the identity and expression weights fitted to a mesh, and
// the meshes of given weights (3V vectors). The bilinear and the linear composite model are the
// two instances; baseline_outputs is the one adapter of both to MethodOutputs.
struct BaselineFace {
  using Weights = std::pair<Eigen::VectorXd, Eigen::VectorXd>;  // identity, expression
  std::function<Weights(const Eigen::VectorXd&)> fit;
  std::function<Eigen::VectorXd(const Eigen::VectorXd&, const Eigen::VectorXd&)> compose;
  std::function<Eigen::VectorXd(const Eigen::VectorXd&)> identity, expression;
};

MethodOutputs baseline_outputs(const data::PreparedData& prep, const BaselineFace& face) {
  MethodOutputs m;
  for (int k : prep.test_meshes()) {
    const auto [id, exp] = face.fit(flat(prep.mesh(k)));
    m.full.push_back(centred(unflat(face.compose(id, exp))));
    m.identity.push_back(centred(unflat(face.identity(id))));
    m.expression.push_back(centred(unflat(face.expression(exp))));
  }
  // Paper §5.1: the source's expression weights with the target's identity weights.
  m.transfer = [face](const mesh::Vertices& s, const mesh::Vertices& t) {
    const auto source = face.fit(flat(s)), target = face.fit(flat(t));
    return centred(unflat(face.compose(target.first, source.second)));
  };
  return m;
}

// The face of a fitted baseline model from its functions (baselines/*.hpp name them alike).
template <typename Model, typename Fit>
BaselineFace face_of(std::shared_ptr<const Model> model, Fit (*fit)(const Model&, const Eigen::VectorXd&),
                     Eigen::VectorXd Fit::*id, Eigen::VectorXd Fit::*exp,
                     Eigen::VectorXd (*compose)(const Model&, const Eigen::VectorXd&, const Eigen::VectorXd&),
                     Eigen::VectorXd (*identity)(const Model&, const Eigen::VectorXd&),
                     Eigen::VectorXd (*expression)(const Model&, const Eigen::VectorXd&)) {
  return {[=](const Eigen::VectorXd& x) {
            Fit f = fit(*model, x);
            return BaselineFace::Weights{std::move(f.*id), std::move(f.*exp)};
          },
          [=](const Eigen::VectorXd& i, const Eigen::VectorXd& e) { return compose(*model, i, e); },
          [=](const Eigen::VectorXd& i) { return identity(*model, i); },
          [=](const Eigen::VectorXd& e) { return expression(*model, e); }};
}

nlohmann::json ranks(int rank_id, int rank_exp, int requested_id, int requested_exp, size_t identities,
                     int expressions) {
  return {{"rank_id", rank_id},
          {"rank_exp", rank_exp},
          {"requested_rank_id", requested_id},
          {"requested_rank_exp", requested_exp},
          {"identities", identities},
          {"expressions", expressions}};
}

std::string rank_label(const std::string& name, int rank_id, int rank_exp) {
  return name + " (" + std::to_string(rank_id) + " x " + std::to_string(rank_exp) + ")";
}

}  // namespace

MethodOutputs bilinear_outputs(const data::PreparedData& prep, const std::vector<int>& ids, int rank_id, int rank_exp) {
  baselines::BilinearOptions o;
  o.rank_id = rank_id;
  o.rank_exp = rank_exp;
  const Eigen::MatrixXd T = training_tensor(prep, ids);
  const int expressions = tensor_expressions(T, ids.size());
  auto b = std::make_shared<const baselines::BilinearModel>(baselines::fit_bilinear(T, int(ids.size()), expressions, o));
  using baselines::BilinearFit;
  MethodOutputs m =
      baseline_outputs(prep, face_of(b, &baselines::fit_bilinear_mesh, &BilinearFit::alpha_id, &BilinearFit::alpha_exp,
                                     &baselines::bilinear_reconstruct, &baselines::bilinear_identity_mesh,
                                     &baselines::bilinear_expression_mesh));
  m.label = rank_label("Bilinear", b->rank_id, b->rank_exp);
  m.kind = "bilinear";
  m.source = "HOSVD of the training identities x expressions, ALS fit per test mesh";
  m.config = ranks(b->rank_id, b->rank_exp, rank_id, rank_exp, ids.size(), expressions);
  m.config["max_iterations"] = b->max_iterations;
  return m;
}

MethodOutputs linear_outputs(const data::PreparedData& prep, const std::vector<int>& ids, int rank_id, int rank_exp) {
  baselines::LinearOptions o;
  o.rank_id = rank_id;
  o.rank_exp = rank_exp;
  const Eigen::MatrixXd T = training_tensor(prep, ids);
  const int expressions = tensor_expressions(T, ids.size());
  auto l = std::make_shared<const baselines::LinearModel>(baselines::fit_linear(T, int(ids.size()), expressions, o));
  using baselines::LinearFit;
  MethodOutputs m = baseline_outputs(
      prep, face_of(l, &baselines::fit_linear_mesh, &LinearFit::a, &LinearFit::b, &baselines::linear_reconstruct,
                    &baselines::linear_identity_mesh, &baselines::linear_expression_mesh));
  m.label = rank_label("Linear composite", l->rank_id, l->rank_exp);
  m.kind = "linear";
  m.source = "PCA of training neutrals + PCA of expression residuals, joint least squares per test mesh";
  m.config = ranks(l->rank_id, l->rank_exp, rank_id, rank_exp, ids.size(), expressions);
  return m;
}

MethodOutputs flame_outputs(const data::PreparedData& prep, const std::vector<int>& ids, int rank_id, int rank_exp) {
  baselines::FlameOptions o;
  o.rank_id = rank_id;
  o.rank_exp = rank_exp;
  const Eigen::MatrixXd T = training_tensor(prep, ids);
  const int expressions = tensor_expressions(T, ids.size());
  auto f = std::make_shared<const baselines::FlameModel>(
      baselines::train_flame(T, int(ids.size()), expressions, prep.faces(), o));
  // The adapter's two weight vectors: identity = (beta, global rotation, neck, translation), the
  // target's head pose staying with its identity in a transfer; expression = (psi, jaw), FLAME's
  // expression parameters and its jaw pose.
  const int nb = f->rank_id, ne = f->rank_exp;
  auto pose = [nb, ne](const Eigen::VectorXd& id, const Eigen::VectorXd& exp) {
    baselines::FlamePose p;
    p.root = id.segment<3>(nb);
    p.neck = id.segment<3>(nb + 3);
    p.translation = id.segment<3>(nb + 6);
    p.jaw = exp.segment<3>(ne);
    return p;
  };
  BaselineFace face;
  face.fit = [f, nb, ne](const Eigen::VectorXd& x) {
    const baselines::FlameFit r = baselines::fit_flame_mesh(*f, x);
    Eigen::VectorXd id(nb + 9), exp(ne + 3);
    id << r.beta, r.theta.root, r.theta.neck, r.theta.translation;
    exp << r.psi, r.theta.jaw;
    return BaselineFace::Weights{id, exp};
  };
  face.compose = [f, nb, ne, pose](const Eigen::VectorXd& id, const Eigen::VectorXd& exp) {
    return baselines::flame_vertices(*f, id.head(nb), exp.head(ne), pose(id, exp));
  };
  face.identity = [f, nb](const Eigen::VectorXd& id) { return baselines::flame_identity_mesh(*f, id.head(nb)); };
  face.expression = [f, nb, ne, pose](const Eigen::VectorXd& exp) {
    return baselines::flame_expression_mesh(*f, exp.head(ne), pose(Eigen::VectorXd::Zero(nb + 9), exp));
  };
  MethodOutputs m = baseline_outputs(prep, face);
  m.label = rank_label("FLAME-style (trained here)", f->rank_id, f->rank_exp);
  m.kind = "flame";
  m.source =
      "FLAME-style model trained on the training identities: template + identity and expression blendshapes + "
      "LBS over root/neck/jaw with learnt skinning weights; Levenberg-Marquardt fit per test mesh";
  m.config = ranks(f->rank_id, f->rank_exp, rank_id, rank_exp, ids.size(), expressions);
  m.config["rounds"] = o.rounds;
  m.config["weight_steps"] = o.weight_steps;
  m.config["smoothness"] = o.smoothness;
  m.config["fit_iterations"] = f->fit_iterations;
  m.config["training_pose_rms_mm"] = f->pose_rms;
  m.config["training_weights_rms_mm"] = f->weights_rms;
  return m;
}

MethodOutputs pca_outputs(const data::PreparedData& prep, const std::vector<int>& ids, int rank) {
  const Eigen::MatrixXd T = training_tensor(prep, ids);
  const baselines::PcaModel p = baselines::fit_pca(T, rank);
  MethodOutputs m;
  m.label = "PCA (" + std::to_string(p.rank) + ")";
  m.kind = "pca";
  m.source = "PCA of every training mesh (all expressions of the training identities), projection per test mesh";
  m.decomposes = false;  // one code for the whole face: no identity or expression mesh, no transfer
  m.config = {{"rank", p.rank},
              {"requested_rank", rank},
              {"meshes", T.cols()},
              {"identities", ids.size()},
              {"expressions", prep.expressions()}};
  for (int k : prep.test_meshes())
    m.full.push_back(centred(unflat(baselines::pca_reconstruct(p, baselines::pca_fit_mesh(p, flat(prep.mesh(k)))))));
  return m;
}

}  // namespace mg::eval
