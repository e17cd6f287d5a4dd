#include "models/baselines/bilinear_model.hpp"

#include <algorithm>
#include <cmath>

#include "autograd/base/error.hpp"
#include "models/baselines/dense_solvers.hpp"

namespace mg::baselines {

namespace {

// The k leading eigenvectors (largest eigenvalue first) of a symmetric positive semi-definite G.
// Each column's sign is fixed (largest-magnitude entry positive) so the factors do not depend on
// the eigensolver's sign choice.
Eigen::MatrixXd leading_eigenvectors(const Eigen::MatrixXd& G, int k) {
  const SymmetricEigen es = descending_eigen(G, "fit_bilinear");
  Eigen::MatrixXd U(G.rows(), k);
  for (int c = 0; c < k; ++c) {
    Eigen::VectorXd u = es.vectors.col(c);
    Eigen::Index imax;
    u.cwiseAbs().maxCoeff(&imax);
    U.col(c) = u(imax) < 0 ? (-u).eval() : u;
  }
  return U;
}

void check_model_sizes(const BilinearModel& m, Eigen::Index id, Eigen::Index exp, const char* what) {
  if (id != m.rank_id || exp != m.rank_exp)
    throw Error(msg(what, ": weights of size ", id, " and ", exp, ", expected r_id = ", m.rank_id,
                    " and r_exp = ", m.rank_exp));
}

}  // namespace

BilinearModel fit_bilinear(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const BilinearOptions& opt) {
  if (n_id < 1 || n_exp < 1)
    throw Error(msg("fit_bilinear: ", n_id, " identities x ", n_exp, " expressions, expected >= 1 each"));
  if (meshes.cols() != Eigen::Index(n_id) * n_exp)
    throw Error(msg("fit_bilinear: meshes has ", meshes.cols(), " columns, expected N_id * N_exp = ", n_id, " * ",
                    n_exp, " = ", Eigen::Index(n_id) * n_exp));
  if (meshes.rows() == 0 || meshes.rows() % 3 != 0)
    throw Error(msg("fit_bilinear: meshes has ", meshes.rows(), " rows, expected 3V (x y z per vertex)"));
  if (opt.rank_id < 1 || opt.rank_exp < 1)
    throw Error(msg("fit_bilinear: ranks ", opt.rank_id, " x ", opt.rank_exp, ", expected >= 1 each"));
  if (opt.max_iterations < 1 || !(opt.tolerance >= 0))
    throw Error(msg("fit_bilinear: max_iterations ", opt.max_iterations, ", tolerance ", opt.tolerance,
                    ": expected >= 1 and >= 0"));
  if (!meshes.allFinite()) throw Error("fit_bilinear: meshes contain a non-finite coordinate");

  BilinearModel m;
  m.n_vertices = int(meshes.rows() / 3);
  m.rank_id = std::min(opt.rank_id, n_id);
  m.rank_exp = std::min(opt.rank_exp, n_exp);
  m.max_iterations = opt.max_iterations;
  m.tolerance = opt.tolerance;
  const Eigen::Index D = meshes.rows();

  // Mode-2 Gram: G_id[i, i'] = sum_j <T[:, i, j], T[:, i', j]>; mode-3 likewise over identities.
  // Column-sliced Gram products sum the same terms as the unfolding T_(2) T_(2)^T without forming it.
  Eigen::MatrixXd G_id = Eigen::MatrixXd::Zero(n_id, n_id), G_exp = Eigen::MatrixXd::Zero(n_exp, n_exp);
  Eigen::MatrixXd X(D, n_id);
  for (int j = 0; j < n_exp; ++j) {
    X = meshes(Eigen::all, Eigen::seqN(j, n_id, n_exp));  // T[:, :, j]: column i * n_exp + j of each identity i
    G_id.noalias() += X.transpose() * X;
  }
  for (int i = 0; i < n_id; ++i) {
    auto Y = meshes.middleCols(Eigen::Index(i) * n_exp, n_exp);
    G_exp.noalias() += Y.transpose() * Y;
  }
  m.U_id = leading_eigenvectors(G_id, m.rank_id);
  m.U_exp = leading_eigenvectors(G_exp, m.rank_exp);

  m.mean_id = m.U_id.colwise().mean().transpose();
  m.gauge = m.U_exp.transpose() * Eigen::VectorXd::Ones(n_exp);
  m.neutral_exp = m.U_exp.row(0).transpose();
  double s0 = m.gauge.dot(m.neutral_exp);
  if (std::abs(s0) > 1e-12 * m.gauge.norm() * m.neutral_exp.norm()) m.neutral_exp /= s0;
  if (!opt.with_core) return m;

  // C_r = T x_2 U_id^T x_3 U_exp^T: first Z_j = T[:, :, j] U_id (3V x r_id), then sum over j.
  m.core = Eigen::MatrixXd::Zero(D, Eigen::Index(m.rank_id) * m.rank_exp);
  Eigen::MatrixXd Z(D, m.rank_id);
  for (int j = 0; j < n_exp; ++j) {
    X = meshes(Eigen::all, Eigen::seqN(j, n_id, n_exp));
    Z.noalias() = X * m.U_id;
    for (int a = 0; a < m.rank_id; ++a)
      for (int b = 0; b < m.rank_exp; ++b) m.core.col(Eigen::Index(a) * m.rank_exp + b) += m.U_exp(j, b) * Z.col(a);
  }
  m.core_gram = m.core.transpose() * m.core;
  return m;
}

BilinearFit fit_bilinear_mesh(const BilinearModel& m, const Eigen::VectorXd& mesh) {
  if (mesh.size() != m.core.rows())
    throw Error(msg("fit_bilinear_mesh: mesh of length ", mesh.size(), ", expected 3V = ", m.core.rows()));
  if (!mesh.allFinite()) throw Error("fit_bilinear_mesh: mesh contains a non-finite coordinate");
  const int ri = m.rank_id, re = m.rank_exp;
  // g = C^T m and H = C^T C: the objective |m - C (a (x) b)|^2 = |m|^2 - 2 x.g + x.H x, x = a (x) b.
  const Eigen::VectorXd g = m.core.transpose() * mesh;
  const Eigen::MatrixXd& H = m.core_gram;
  BilinearFit fit;
  fit.alpha_id = m.mean_id;
  fit.alpha_exp = m.U_exp.colwise().mean().transpose();
  auto kron = [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    Eigen::VectorXd x(Eigen::Index(ri) * re);
    for (int i = 0; i < ri; ++i) x.segment(Eigen::Index(i) * re, re) = a(i) * b;
    return x;
  };
  // Normal equations of one factor with the other fixed; the small systems (r x r) are solved with
  // a rank-revealing decomposition so a core slice that is zero (rank above the data's) is harmless.
  auto solve = [](const Eigen::MatrixXd& A, const Eigen::VectorXd& rhs) { return LeastSquares(A).solve(rhs); };
  Eigen::VectorXd x = kron(fit.alpha_id, fit.alpha_exp);
  for (fit.iterations = 1; fit.iterations <= m.max_iterations; ++fit.iterations) {
    // alpha_id given alpha_exp: A[a, a'] = sum_{b, b'} e_b e_b' H[(a b), (a' b')], rhs[a] = sum_b e_b g[(a b)].
    const Eigen::VectorXd& e = fit.alpha_exp;
    Eigen::MatrixXd A(ri, ri);
    Eigen::VectorXd rhs(ri);
    for (int a = 0; a < ri; ++a) {
      rhs(a) = g.segment(Eigen::Index(a) * re, re).dot(e);
      for (int a2 = 0; a2 < ri; ++a2)
        A(a, a2) = e.dot(H.block(Eigen::Index(a) * re, Eigen::Index(a2) * re, re, re) * e);
    }
    fit.alpha_id = solve(A, rhs);
    // alpha_exp given alpha_id: B[b, b'] = sum_{a, a'} d_a d_a' H[(a b), (a' b')].
    const Eigen::VectorXd& d = fit.alpha_id;
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(re, re);
    Eigen::VectorXd rhs_e = Eigen::VectorXd::Zero(re);
    for (int a = 0; a < ri; ++a) {
      rhs_e += d(a) * g.segment(Eigen::Index(a) * re, re);
      for (int a2 = 0; a2 < ri; ++a2)
        B += (d(a) * d(a2)) * H.block(Eigen::Index(a) * re, Eigen::Index(a2) * re, re, re);
    }
    fit.alpha_exp = solve(B, rhs_e);
    // Gauge (see header): move the scale into alpha_id; the product is unchanged.
    double s = m.gauge.dot(fit.alpha_exp);
    if (std::abs(s) > 1e-12 * m.gauge.norm() * fit.alpha_exp.norm()) fit.alpha_exp /= s, fit.alpha_id *= s;
    Eigen::VectorXd x_new = kron(fit.alpha_id, fit.alpha_exp);
    double change = (x_new - x).norm(), scale = x_new.norm();
    x = x_new;
    if (change <= m.tolerance * scale) break;
  }
  fit.iterations = std::min(fit.iterations, m.max_iterations);
  return fit;
}

double bilinear_projection_residual(const BilinearModel& m, const Eigen::MatrixXd& meshes) {
  const Eigen::Index n_id = m.U_id.rows(), n_exp = m.U_exp.rows();
  if (meshes.cols() != n_id * n_exp || meshes.rows() != 3 * Eigen::Index(m.n_vertices))
    throw Error(msg("bilinear_projection_residual: meshes is ", meshes.rows(), " x ", meshes.cols(), ", expected ",
                    3 * Eigen::Index(m.n_vertices), " x ", n_id * n_exp));
  const Eigen::MatrixXd P_id = m.U_id * m.U_id.transpose(), P_exp = m.U_exp * m.U_exp.transpose();
  // Identity i's block of the projection: (sum_k P_id(i, k) T_k) P_exp, T_k = identity k's 3V x N_exp block.
  Eigen::MatrixXd B(meshes.rows(), n_exp);
  double sq = 0.0;
  for (Eigen::Index i = 0; i < n_id; ++i) {
    B.setZero();
    for (Eigen::Index k = 0; k < n_id; ++k) B += P_id(i, k) * meshes.middleCols(k * n_exp, n_exp);
    sq += (meshes.middleCols(i * n_exp, n_exp) - B * P_exp).squaredNorm();
  }
  return std::sqrt(sq);
}

Eigen::VectorXd bilinear_reconstruct(const BilinearModel& m, const Eigen::VectorXd& alpha_id,
                                     const Eigen::VectorXd& alpha_exp) {
  check_model_sizes(m, alpha_id.size(), alpha_exp.size(), "bilinear_reconstruct");
  Eigen::VectorXd x(Eigen::Index(m.rank_id) * m.rank_exp);
  for (int a = 0; a < m.rank_id; ++a) x.segment(Eigen::Index(a) * m.rank_exp, m.rank_exp) = alpha_id(a) * alpha_exp;
  return m.core * x;  // eq. (10)
}

Eigen::VectorXd bilinear_identity_mesh(const BilinearModel& m, const Eigen::VectorXd& alpha_id) {
  return bilinear_reconstruct(m, alpha_id, m.neutral_exp);
}

Eigen::VectorXd bilinear_expression_mesh(const BilinearModel& m, const Eigen::VectorXd& alpha_exp) {
  return bilinear_reconstruct(m, m.mean_id, alpha_exp);
}

}  // namespace mg::baselines
