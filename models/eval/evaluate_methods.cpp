// The methods of Table 1 on the test meshes: trained runs and the two baselines (SPEC §7).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "autograd/base/error.hpp"
#include "models/baselines/bilinear_model.hpp"
#include "models/eval/evaluate.hpp"
#include "models/infer/latent_ops.hpp"
#include "models/baselines/linear_model.hpp"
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

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(msg(path, ": cannot be read"));
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    throw Error(msg(path, ": not valid JSON (", printable(e.what(), 400), ")"));
  }
}

void require_run(const std::string& run) {
  if (!fs::is_directory(run)) throw Error(msg("--run ", run, ": no such directory"));
  if (!fs::exists(run + "/config.json"))
    throw Error(msg("--run ", run, ": not a run directory (no config.json; run meshgrad train first)"));
}

Eigen::VectorXd flat(const mesh::Vertices& V) { return Eigen::Map<const Eigen::VectorXd>(V.data(), V.size()); }

mesh::Vertices unflat(const Eigen::VectorXd& x) {
  return Eigen::Map<const mesh::Vertices>(x.data(), x.size() / 3, 3);
}

}  // namespace

Eigen::MatrixXd training_tensor(const data::PreparedData& prep, const std::vector<int>& ids) {
  if (!prep.grid())
    throw Error(msg(prep.dir(), ": the baselines need every expression of every identity (an fwh-layout prep)"));
  const int E = prep.expressions(), V = prep.vertices();
  Eigen::MatrixXd T(3 * V, int(ids.size()) * E);
  for (size_t i = 0; i < ids.size(); ++i)
    for (int j = 0; j < E; ++j) T.col(int(i) * E + j) = flat(prep.mesh(ids[i] * E + j));
  return T;
}

std::vector<int> baseline_identities(const data::PreparedData& prep, double validation_fraction) {
  const auto& train = prep.train_identities();
  const std::vector<int> val = model::validation_identities(train, validation_fraction);
  std::vector<int> out;
  for (int i : train)
    if (std::find(val.begin(), val.end(), i) == val.end()) out.push_back(i);
  return out;
}

std::string recorded_prep(const std::string& run) {
  require_run(run);
  const std::string path = run + "/run.json";
  if (fs::exists(path)) {
    auto j = read_json(path);
    if (j.contains("prep") && j["prep"].is_string()) return j["prep"].get<std::string>();
  }
  throw UsageError(msg("eval: ", run, " does not record the prepared data it was trained on (no \"prep\" in ", path,
                       "); pass --prep PREP"));
}

std::string run_label(const std::string& run) {
  require_run(run);
  const model::Config c = model::load_config(run + "/config.json");
  if (c.model.variant == model::Variant::MeshAE) return "MeshAE";
  const bool dr = c.model.features == model::FeatureKind::DR;
  if (dr && c.model.fusion) return "Ours";
  if (dr) return "Ours w/o fusion";
  if (c.model.fusion) return "Ours w/o DR";
  return "Ours w/o DR & fusion";
}

MethodOutputs network_outputs(const std::string& run, const data::PreparedData& prep, int fit_steps,
                              model::FitLoss fit_loss, double fit_lr) {
  MethodOutputs m;
  m.label = run_label(run);
  if (fit_steps > 0)
    m.label += msg(" (codes fitted to the ", fit_loss == model::FitLoss::Vertices ? "vertices" : "features", ", ",
                   fit_steps, " steps)");
  m.kind = "network";
  m.source = run;
  auto net = std::make_shared<model::TrainedModel>(model::TrainedModel::open(run));
  m.config = model::to_json(net->config());
  m.decomposes = net->config().model.variant != model::Variant::MeshAE;
  if (net->vertices() != prep.vertices())
    throw Error(msg("--run ", run, ": the model has ", net->vertices(), " vertices, the prepared data ", prep.dir(),
                    " has ", prep.vertices()));
  for (int k : prep.test_meshes()) {
    const model::Codes c =
        fit_steps > 0 ? net->fit(prep.mesh(k), fit_steps, fit_lr, fit_loss) : net->encode(prep.mesh(k));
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

static std::string rank_label(const std::string& name, int rank_id, int rank_exp) {
  return name + " (" + std::to_string(rank_id) + " x " + std::to_string(rank_exp) + ")";
}

MethodOutputs bilinear_outputs(const data::PreparedData& prep, const std::vector<int>& ids, int rank_id, int rank_exp) {
  baselines::BilinearOptions o;
  o.rank_id = rank_id;
  o.rank_exp = rank_exp;
  auto b = std::make_shared<baselines::BilinearModel>(
      baselines::fit_bilinear(training_tensor(prep, ids), int(ids.size()), prep.expressions(), o));
  MethodOutputs m;
  m.label = rank_label("Bilinear", b->rank_id, b->rank_exp);
  m.kind = "bilinear";
  m.source = "HOSVD of the training identities x expressions, ALS fit per test mesh";
  m.config = {{"rank_id", b->rank_id}, {"rank_exp", b->rank_exp}, {"requested_rank_id", rank_id},
              {"requested_rank_exp", rank_exp}, {"max_iterations", b->max_iterations},
              {"identities", ids.size()}, {"expressions", prep.expressions()}};
  for (int k : prep.test_meshes()) {
    const auto fit = baselines::fit_bilinear_mesh(*b, flat(prep.mesh(k)));
    m.full.push_back(centred(unflat(baselines::bilinear_reconstruct(*b, fit.alpha_id, fit.alpha_exp))));
    m.identity.push_back(centred(unflat(baselines::bilinear_identity_mesh(*b, fit.alpha_id))));
    m.expression.push_back(centred(unflat(baselines::bilinear_expression_mesh(*b, fit.alpha_exp))));
  }
  // Paper §5.1: the source's expression weights with the target's identity weights.
  m.transfer = [b](const mesh::Vertices& s, const mesh::Vertices& t) {
    const auto fs_ = baselines::fit_bilinear_mesh(*b, flat(s)), ft = baselines::fit_bilinear_mesh(*b, flat(t));
    return centred(unflat(baselines::bilinear_reconstruct(*b, ft.alpha_id, fs_.alpha_exp)));
  };
  return m;
}

MethodOutputs linear_outputs(const data::PreparedData& prep, const std::vector<int>& ids, int rank_id, int rank_exp) {
  baselines::LinearOptions o;
  o.rank_id = rank_id;
  o.rank_exp = rank_exp;
  auto l = std::make_shared<baselines::LinearModel>(
      baselines::fit_linear(training_tensor(prep, ids), int(ids.size()), prep.expressions(), o));
  MethodOutputs m;
  m.label = rank_label("Linear composite", l->rank_id, l->rank_exp);
  m.kind = "linear";
  m.source = "PCA of training neutrals + PCA of expression residuals, joint least squares per test mesh";
  m.config = {{"rank_id", l->rank_id}, {"rank_exp", l->rank_exp}, {"requested_rank_id", rank_id},
              {"requested_rank_exp", rank_exp}, {"identities", ids.size()}, {"expressions", prep.expressions()}};
  for (int k : prep.test_meshes()) {
    const auto fit = baselines::fit_linear_mesh(*l, flat(prep.mesh(k)));
    m.full.push_back(centred(unflat(baselines::linear_reconstruct(*l, fit.a, fit.b))));
    m.identity.push_back(centred(unflat(baselines::linear_identity_mesh(*l, fit.a))));
    m.expression.push_back(centred(unflat(baselines::linear_expression_mesh(*l, fit.b))));
  }
  m.transfer = [l](const mesh::Vertices& s, const mesh::Vertices& t) {
    const auto fs_ = baselines::fit_linear_mesh(*l, flat(s)), ft = baselines::fit_linear_mesh(*l, flat(t));
    return centred(unflat(baselines::linear_reconstruct(*l, ft.a, fs_.b)));
  };
  return m;
}

}  // namespace mg::eval
