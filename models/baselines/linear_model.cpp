#include "models/baselines/linear_model.hpp"

#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"

namespace mg::baselines {

LinearModel fit_linear(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const LinearOptions& opt) {
  if (n_id < 2 || n_exp < 2)
    throw Error(msg("fit_linear: ", n_id, " identities x ", n_exp,
                    " expressions, expected >= 2 each (PCA of identities and of residuals)"));
  if (meshes.cols() != Eigen::Index(n_id) * n_exp)
    throw Error(msg("fit_linear: meshes has ", meshes.cols(), " columns, expected N_id * N_exp = ", n_id, " * ", n_exp,
                    " = ", Eigen::Index(n_id) * n_exp));
  if (meshes.rows() == 0 || meshes.rows() % 3 != 0)
    throw Error(msg("fit_linear: meshes has ", meshes.rows(), " rows, expected 3V (x y z per vertex)"));
  if (opt.rank_id < 1 || opt.rank_exp < 1)
    throw Error(msg("fit_linear: ranks ", opt.rank_id, " x ", opt.rank_exp, ", expected >= 1 each"));
  if (!meshes.allFinite()) throw Error("fit_linear: meshes contain a non-finite coordinate");
  const Eigen::Index D = meshes.rows();
  LinearModel m;
  m.n_vertices = int(D / 3);
  m.rank_id = int(std::min<Eigen::Index>({opt.rank_id, n_id - 1, D}));
  m.rank_exp = int(std::min<Eigen::Index>({opt.rank_exp, Eigen::Index(n_id) * (n_exp - 1), D}));

  const Eigen::MatrixXd neutrals = meshes(Eigen::all, Eigen::seqN(0, n_id, n_exp));  // column i * n_exp
  m.mean = neutrals.rowwise().mean();
  m.U_id = principal_directions(neutrals.colwise() - m.mean, m.rank_id, m.sigma_id, "fit_linear");

  Eigen::MatrixXd residuals(D, Eigen::Index(n_id) * (n_exp - 1));
  for (int i = 0; i < n_id; ++i)
    for (int j = 1; j < n_exp; ++j)
      residuals.col(Eigen::Index(i) * (n_exp - 1) + j - 1) = meshes.col(Eigen::Index(i) * n_exp + j) - neutrals.col(i);
  m.U_exp = principal_directions(residuals, m.rank_exp, m.sigma_exp, "fit_linear");

  Eigen::MatrixXd basis(D, m.rank_id + m.rank_exp);
  basis << m.U_id, m.U_exp;
  m.basis = LeastSquares(basis);
  return m;
}

LinearFit fit_linear_mesh(const LinearModel& m, const Eigen::VectorXd& mesh) {
  if (mesh.size() != m.mean.size())
    throw Error(msg("fit_linear_mesh: mesh of length ", mesh.size(), ", expected 3V = ", m.mean.size()));
  if (!mesh.allFinite()) throw Error("fit_linear_mesh: mesh contains a non-finite coordinate");
  Eigen::VectorXd ab = m.basis.solve(mesh - m.mean);  // joint least squares of [U_id U_exp] (a; b) = mesh - n-bar
  return {ab.head(m.rank_id), ab.tail(m.rank_exp)};
}

Eigen::VectorXd linear_reconstruct(const LinearModel& m, const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  if (a.size() != m.rank_id || b.size() != m.rank_exp)
    throw Error(msg("linear_reconstruct: weights of size ", a.size(), " and ", b.size(), ", expected ", m.rank_id,
                    " and ", m.rank_exp));
  return m.mean + m.U_id * a + m.U_exp * b;
}

Eigen::VectorXd linear_identity_mesh(const LinearModel& m, const Eigen::VectorXd& a) {
  return linear_reconstruct(m, a, Eigen::VectorXd::Zero(m.rank_exp));
}

Eigen::VectorXd linear_expression_mesh(const LinearModel& m, const Eigen::VectorXd& b) {
  return linear_reconstruct(m, Eigen::VectorXd::Zero(m.rank_id), b);
}

namespace {

void check_grid(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const char* what) {
  if (n_id < 1 || n_exp < 1 || meshes.cols() != Eigen::Index(n_id) * n_exp || meshes.rows() == 0 ||
      meshes.rows() % 3 != 0)
    throw Error(msg(what, ": meshes is ", meshes.rows(), " x ", meshes.cols(), ", expected 3V x ", n_id, " * ", n_exp));
}

}  // namespace

AdditiveModel fit_additive(const Eigen::MatrixXd& meshes, int n_id, int n_exp) {
  check_grid(meshes, n_id, n_exp, "fit_additive");
  AdditiveModel m;
  m.b = Eigen::MatrixXd::Zero(meshes.rows(), n_exp);
  for (int i = 0; i < n_id; ++i) m.b += meshes.middleCols(Eigen::Index(i) * n_exp, n_exp);
  m.b /= double(n_id);                    // column means
  m.b.colwise() -= m.b.rowwise().mean();  // minus the grand mean: sum_j b_j = 0
  return m;
}

Eigen::MatrixXd additive_identity_terms(const AdditiveModel& m, const Eigen::MatrixXd& meshes, int n_id) {
  const int n_exp = int(m.b.cols());
  check_grid(meshes, n_id, n_exp, "additive_identity_terms");
  if (meshes.rows() != m.b.rows())
    throw Error(msg("additive_identity_terms: meshes have ", meshes.rows(), " rows, the model ", m.b.rows()));
  Eigen::MatrixXd a(meshes.rows(), n_id);
  const Eigen::VectorXd b_mean = m.b.rowwise().mean();  // 0 up to rounding for a fitted model
  for (int i = 0; i < n_id; ++i) a.col(i) = meshes.middleCols(Eigen::Index(i) * n_exp, n_exp).rowwise().mean() - b_mean;
  return a;
}

double additive_residual(const AdditiveModel& m, const Eigen::MatrixXd& meshes, int n_id) {
  const Eigen::MatrixXd a = additive_identity_terms(m, meshes, n_id);
  const int n_exp = int(m.b.cols());
  double sq = 0.0;
  for (int i = 0; i < n_id; ++i)
    sq += ((meshes.middleCols(Eigen::Index(i) * n_exp, n_exp) - m.b).colwise() - a.col(i)).squaredNorm();
  return std::sqrt(sq);
}

}  // namespace mg::baselines
