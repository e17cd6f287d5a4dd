#pragma once
// Linear composite face model (3DMM-style; docs/baselines.md):
//   M = n-bar + U_id a + U_exp b
// n-bar: the mean neutral (expression 0) of the training identities; U_id: leading principal
// directions of the neutrals (centred on n-bar); U_exp: leading principal directions of the
// expression residuals M(i, j) - M(i, 0), j >= 1, NOT centred (b = 0 is the neutral expression,
// so the identity and expression parts separate additively).
//   identity mesh   = n-bar + U_id a     (the fit's identity on the neutral expression)
//   expression mesh = n-bar + U_exp b    (the fit's expression on the mean neutral face)
// A mesh is fitted by one joint least-squares solve for (a, b) (min-norm if the two subspaces
// share directions).
//
// Shapes (double): meshes is 3V by (N_id * N_exp), column i * N_exp + j = mesh (identity i,
// expression j), flattened x0 y0 z0 x1 ...; U_id 3V by r_id, U_exp 3V by r_exp, orthonormal columns.
#include <Eigen/Core>

#include "models/baselines/dense_solvers.hpp"

namespace mg::baselines {

struct LinearOptions {
  int rank_id = 50, rank_exp = 25;  // clamped to N_id - 1 and N_id * (N_exp - 1) (and 3V)
};

struct LinearModel {
  int n_vertices = 0;
  int rank_id = 0, rank_exp = 0;        // after clamping
  Eigen::VectorXd mean;                 // 3V: n-bar
  Eigen::MatrixXd U_id, U_exp;          // 3V by r_id, 3V by r_exp
  Eigen::VectorXd sigma_id, sigma_exp;  // singular values of the two data matrices (descending)
  LeastSquares basis;                   // of [U_id U_exp], for the joint fit
};

struct LinearFit {
  Eigen::VectorXd a;  // r_id
  Eigen::VectorXd b;  // r_exp
};

// PCA via the Gram matrices (N_id^2 and (N_id (N_exp - 1))^2): cost O(3V N^2) for N meshes.
// Throws mg::Error when meshes is not 3V by n_id * n_exp, n_id < 2, n_exp < 2 or a rank < 1.
LinearModel fit_linear(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const LinearOptions& opt = {});

LinearFit fit_linear_mesh(const LinearModel& m, const Eigen::VectorXd& mesh);  // mesh: 3V
Eigen::VectorXd linear_reconstruct(const LinearModel& m, const Eigen::VectorXd& a, const Eigen::VectorXd& b);
Eigen::VectorXd linear_identity_mesh(const LinearModel& m, const Eigen::VectorXd& a);
Eigen::VectorXd linear_expression_mesh(const LinearModel& m, const Eigen::VectorXd& b);

// Additive model T(i, j) ~ a_i + b_j (an identity term plus an expression term; the linearity
// diagnostic of docs/evaluation.md). Least squares with the gauge sum_j b_j = 0:
//   b_j = mean_i T(i, j) - mean of all, a_i = mean_j T(i, j)
// so the fit is row mean + column mean - grand mean. Layout of `meshes` as above.
struct AdditiveModel {
  Eigen::MatrixXd b;  // 3V by N_exp, columns sum to 0
};
AdditiveModel fit_additive(const Eigen::MatrixXd& meshes, int n_id, int n_exp);
// a_i of n_id (new) identities given b: the least-squares a_i = mean_j (T(i, j) - b_j) over all
// N_exp meshes of identity i. Returns 3V by n_id.
Eigen::MatrixXd additive_identity_terms(const AdditiveModel& m, const Eigen::MatrixXd& meshes, int n_id);
// || T - (a_i + b_j) ||_F over the n_id x N_exp meshes, a from additive_identity_terms.
double additive_residual(const AdditiveModel& m, const Eigen::MatrixXd& meshes, int n_id);

}  // namespace mg::baselines
