// Linearity diagnostic (docs/evaluation.md): how much of the data a bilinear or an additive
// model explains, on the training tensor and on the test identities, before Table 1 is read.
#include <cmath>

#include "autograd/base/error.hpp"
#include "models/baselines/bilinear_model.hpp"
#include "models/eval/evaluate.hpp"
#include "models/baselines/linear_model.hpp"

namespace mg::eval {

namespace {

using json = nlohmann::json;

// The test ALS at full rank needs a core of 3V x (r_id r_exp) and its Gram matrix: skipped when
// forming the Gram would cost more than this many multiply-adds (FaceWarehouse at 140 x 47 would).
constexpr double kMaxCoreGramWork = 2e10;

// ||T - mean column of T||_F: the variation about the mean mesh.
double spread_about_mean(const Eigen::MatrixXd& T) { return (T.colwise() - T.rowwise().mean()).norm(); }

json relative(double residual, double denominator) {
  if (!(denominator > 0)) return nullptr;  // every mesh identical: the ratio is undefined
  return residual / denominator;
}

struct Data {
  Eigen::MatrixXd train, test;
  int n_train = 0, n_test = 0, n_exp = 0;
  double den_train = 0, den_test = 0;
};

json bilinear_row(const Data& d, const std::string& name, int rank_id, int rank_exp) {
  baselines::BilinearOptions o;
  o.rank_id = rank_id;
  o.rank_exp = rank_exp;
  const int ri = std::min(rank_id, d.n_train), re = std::min(rank_exp, d.n_exp);
  const double work = double(ri) * re * double(ri) * re * double(d.train.rows());
  o.with_core = work <= kMaxCoreGramWork;
  const baselines::BilinearModel b = baselines::fit_bilinear(d.train, d.n_train, d.n_exp, o);
  json row = {{"fit", name},
              {"model", "bilinear"},
              {"rank_id", b.rank_id},
              {"rank_exp", b.rank_exp},
              {"requested_rank_id", rank_id},
              {"requested_rank_exp", rank_exp},
              {"train", relative(baselines::bilinear_projection_residual(b, d.train), d.den_train)}};
  if (!o.with_core) {
    row["test"] = nullptr;
    row["note"] = "test fit not computed: the core's Gram matrix would cost " + std::to_string(work) + " multiply-adds";
    return row;
  }
  double sq = 0.0;
  for (Eigen::Index c = 0; c < d.test.cols(); ++c) {
    const auto f = baselines::fit_bilinear_mesh(b, d.test.col(c));
    sq += (d.test.col(c) - baselines::bilinear_reconstruct(b, f.alpha_id, f.alpha_exp)).squaredNorm();
  }
  row["test"] = relative(std::sqrt(sq), d.den_test);
  return row;
}

json additive_row(const Data& d) {
  const baselines::AdditiveModel a = baselines::fit_additive(d.train, d.n_train, d.n_exp);
  return {{"fit", "additive a_i + b_j"},
          {"model", "additive"},
          {"rank_id", nullptr},
          {"rank_exp", nullptr},
          {"train", relative(baselines::additive_residual(a, d.train, d.n_train), d.den_train)},
          {"test", relative(baselines::additive_residual(a, d.test, d.n_test), d.den_test)}};
}

}  // namespace

json linearity_diagnostic(const data::PreparedData& prep, const std::vector<int>& train_ids, int rank_id,
                          int rank_exp) {
  Data d;
  d.train = training_tensor(prep, train_ids);
  d.test = training_tensor(prep, prep.test_identities());
  d.n_train = int(train_ids.size());
  d.n_test = int(prep.test_identities().size());
  d.n_exp = prep.expressions();
  d.den_train = spread_about_mean(d.train);
  d.den_test = spread_about_mean(d.test);
  json rows = json::array();
  rows.push_back(bilinear_row(d, "bilinear, the network's latent sizes", rank_id, rank_exp));
  rows.push_back(bilinear_row(d, "bilinear (50, 25)", 50, 25));
  rows.push_back(bilinear_row(d, "bilinear, full rank (N_id, N_exp)", d.n_train, d.n_exp));
  rows.push_back(additive_row(d));
  return {{"residual", "||T - T_fit||_F / ||T - T_mean||_F, T the meshes (positions, mm, 3V x meshes), T_mean their "
                       "mean mesh in every column; null if every mesh is identical"},
          {"train", "the baselines' training identities x all expressions; bilinear: the truncated HOSVD's own "
                    "projection (training weights = rows of U_id, U_exp); additive: a_i = row mean, b_j = column mean "
                    "- grand mean"},
          {"test", "the test identities x all expressions, models fitted on the training tensor; bilinear: ALS per "
                   "mesh (as in Table 1); additive: b_j from training, a_i = mean_j (T_ij - b_j) per test identity"},
          {"train_meshes", d.train.cols()},
          {"test_meshes", d.test.cols()},
          {"fits", rows}};
}

}  // namespace mg::eval
