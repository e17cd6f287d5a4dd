#pragma once
// Bilinear face model (Cao et al. 2014, FaceWarehouse; paper §4.3.1 eq. 10; docs/baselines.md):
//   M = C_r x_2 alpha_id x_3 alpha_exp
// with C_r (3V x r_id x r_exp) the HOSVD core of the training tensor T (3V x N_id x N_exp),
// truncated in the identity and expression modes. T is NOT mean-centred: eq. (10) has no mean
// term, and the mean face lives in the core's leading slices.
//
// Shapes (all double):
//   meshes: 3V by (N_id * N_exp); column i * N_exp + j is mesh (identity i, expression j),
//           flattened x0 y0 z0 x1 ... (the row-major #V by 3 layout). Expression 0 is neutral.
//   core:   3V by (r_id * r_exp); column a * r_exp + b is C_r[:, a, b].
//   U_id:   N_id by r_id, U_exp: N_exp by r_exp — orthonormal columns (leading eigenvectors of the
//           mode-2 / mode-3 Gram matrices); row i of U_id is training identity i's alpha_id.
// Memory: the core holds 3V * r_id * r_exp doubles (ICT full resolution, 50 x 25: 282 MB).
//
// Gauge: C x (s a) x (b / s) is the same mesh for every s != 0, but identity and expression meshes
// are not. Fits fix s by phi(alpha_exp) = 1 with phi = U_exp^T 1: untruncated, this says "the
// expression is an affine combination of the training expressions" (coefficients sum to 1, as in
// FaceWarehouse's blendshapes B_0 + sum beta_k (B_k - B_0)); every training row satisfies it then.
// alpha_exp(neutral) is row 0 of U_exp scaled to the same gauge, so the identity mesh of a fitted
// training neutral is that neutral exactly, and of any of its expressions whenever the training
// expressions are affine in the weights (phi = 1 on every row).
#include <Eigen/Core>

namespace mg::baselines {

struct BilinearOptions {
  int rank_id = 50, rank_exp = 25;  // clamped to N_id and N_exp
  int max_iterations = 100;         // ALS sweeps (alpha_id then alpha_exp) per fitted mesh
  double tolerance = 1e-12;         // stop when the weights' product alpha_id (x) alpha_exp moves less (relative)
  bool with_core = true;  // false: factors U_id, U_exp only (no core, no ALS), for bilinear_projection_residual
};

struct BilinearModel {
  int n_vertices = 0;             // V (rows of core = 3V)
  int rank_id = 0, rank_exp = 0;  // after clamping
  Eigen::MatrixXd core;           // 3V by r_id * r_exp
  Eigen::MatrixXd U_id, U_exp;    // N_id by r_id, N_exp by r_exp
  Eigen::VectorXd mean_id;        // r_id: alpha_id-bar, the mean of U_id's rows (the mean face's identity)
  Eigen::VectorXd neutral_exp;    // r_exp: alpha_exp(neutral) = row 0 of U_exp (expression 0), in the fits' gauge
  Eigen::VectorXd gauge;          // r_exp: phi = U_exp^T 1, fits scale alpha_exp to phi . alpha_exp = 1
  Eigen::MatrixXd core_gram;      // (r_id r_exp)^2: core^T core, so that ALS costs no 3V-sized work per sweep
  int max_iterations = 100;
  double tolerance = 1e-12;
};

struct BilinearFit {
  Eigen::VectorXd alpha_id;   // r_id
  Eigen::VectorXd alpha_exp;  // r_exp, phi . alpha_exp = 1 (see Gauge) unless phi . alpha_exp was 0
  int iterations = 0;
};

// HOSVD of the training tensor. Cost O(3V (N_id^2 N_exp + N_exp^2 N_id + N_id N_exp r_id)); mode 1
// (3V) is never unfolded: the id / exp factors come from Gram matrices of size N_id^2 and N_exp^2.
// Throws mg::Error when meshes is not 3V by n_id * n_exp, or a rank is < 1.
BilinearModel fit_bilinear(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const BilinearOptions& opt = {});

// Alternating least squares for one mesh (3V): init alpha_id = mean_id and alpha_exp = the mean of
// U_exp's rows, then sweeps of exact least-squares updates until the tolerance or max_iterations.
BilinearFit fit_bilinear_mesh(const BilinearModel& m, const Eigen::VectorXd& mesh);

// ||T - T x_2 (U_id U_id^T) x_3 (U_exp U_exp^T)||_F: the residual of the truncated HOSVD on its
// own training tensor T (the layout of fit_bilinear; the model's factors must come from T's shape).
// Mesh (i, j) of the projection is C_r x_2 U_id(i, :) x_3 U_exp(j, :), the model with the training
// weights. Exact (rounding only) at full ranks. Cost O(3V N_exp N_id (N_id + N_exp)); needs no core.
double bilinear_projection_residual(const BilinearModel& m, const Eigen::MatrixXd& meshes);

// C_r x_2 alpha_id x_3 alpha_exp (3V).
Eigen::VectorXd bilinear_reconstruct(const BilinearModel& m, const Eigen::VectorXd& alpha_id,
                                     const Eigen::VectorXd& alpha_exp);
// C_r x_2 alpha_id x_3 alpha_exp(neutral): the identity mesh (docs/baselines.md).
Eigen::VectorXd bilinear_identity_mesh(const BilinearModel& m, const Eigen::VectorXd& alpha_id);
// C_r x_2 alpha_id-bar x_3 alpha_exp: the expression on the mean face (docs/baselines.md).
Eigen::VectorXd bilinear_expression_mesh(const BilinearModel& m, const Eigen::VectorXd& alpha_exp);

}  // namespace mg::baselines
