#pragma once
// FLAME-style face model, trained here (Li et al., SIGGRAPH Asia 2017; docs/baselines.md,
// "FLAME-style (trained here)"). FLAME's own model file is licence-gated; the paper we reproduce
// trained FLAME on its own data, and so does this:
//   M(beta, psi, theta) = LBS(T_bar + S beta + E psi, J(beta), theta, W)
// T_bar: the mean training neutral (the template); S: identity blendshapes, the principal directions
// of the training neutrals around T_bar; E: expression blendshapes, the principal directions of the
// training meshes' residuals after their pose is removed ("unposed") and their identity's neutral
// subtracted; LBS over the chain root (global) -> neck -> jaw (flame_kinematics.hpp), theta one
// axis-angle rotation per joint plus a global translation; W (V by 3) learnt from the training meshes;
// J(beta) = J_reg (T_bar + S beta), J_reg a fixed 3 by V regressor (each row sums to 1, so the joints
// translate with the mesh). FLAME's pose-corrective blendshapes and its eyes are left out.
//
// Shapes (double): meshes is 3V by (N_id * N_exp), column i * N_exp + j = mesh (identity i,
// expression j), expression 0 the neutral (the rest pose, theta = 0 and psi = 0 by definition),
// flattened x0 y0 z0 x1 ... (mm, y up, as the prepared data is); faces #F by 3 (the smoothness
// prior's edges).
#include <Eigen/Core>
#include <vector>

#include "mesh/types.hpp"
#include "models/baselines/dense_solvers.hpp"
#include "models/baselines/flame_kinematics.hpp"

namespace mg::baselines {

struct FlameOptions {
  int rank_id = 50, rank_exp = 25;  // clamped to N_id - 1 and N_id * (N_exp - 1) (and 3V)
  int rounds = 3;                   // alternations of pose fit, weights, expression basis
  int weight_steps = 60;            // Adam steps on W's logits per round
  double weight_lr = 0.05;          // their learning rate
  // lambda of the smoothness prior: lambda * mean over mesh edges of |W_u - W_v|^2 beside the mean
  // squared vertex error (mm^2) of the training meshes.
  double smoothness = 1.0;
  int fit_iterations = 100;  // Levenberg-Marquardt iterations per mesh, at most
};

// theta: the rotation of each joint relative to its parent (axis-angle, radians), and a global
// translation (mm). Global rotation and translation are rigid placement, not expression.
struct FlamePose {
  Eigen::Vector3d root = Eigen::Vector3d::Zero(), neck = Eigen::Vector3d::Zero(), jaw = Eigen::Vector3d::Zero();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

struct FlameModel {
  int n_vertices = 0;
  int rank_id = 0, rank_exp = 0;        // after clamping
  Eigen::VectorXd T_bar;                // 3V: the template (mean training neutral)
  Eigen::MatrixXd S, E;                 // 3V by r_id, 3V by r_exp, orthonormal columns
  Eigen::VectorXd sigma_id, sigma_exp;  // singular values of the two data matrices (descending)
  Eigen::MatrixXd W;                    // V by 3 skinning weights, rows on the simplex
  Eigen::MatrixXd J_regressor;          // 3 by V, rows sum to 1
  flame::Joints J_bar;                  // J_reg T_bar: the template's joints (row k = joint k)
  Eigen::MatrixXd JS;                   // 9 by r_id: J_reg S, d (joint k, coordinate c) / d beta at row 3k + c
  LeastSquares basis;                   // of [S E]: the fit's initial beta, psi at zero pose
  int fit_iterations = 100;
  // Training record, per round: RMS vertex error (mm) of the pose fits, and after the weights step.
  std::vector<double> pose_rms, weights_rms;
};

struct FlameFit {
  Eigen::VectorXd beta, psi;  // r_id, r_exp
  FlamePose theta;
  int iterations = 0;
  double rms = 0;  // RMS vertex error of the fit (mm)
};

// Trains the model (docs/baselines.md says how). Deterministic: the same data give the same model,
// bit for bit. Throws mg::Error when meshes is not 3V by n_id * n_exp, n_id < 2, n_exp < 2, a
// rank < 1, a coordinate is not finite or a face index is out of range.
FlameModel train_flame(const Eigen::MatrixXd& meshes, int n_id, int n_exp, const mesh::Faces& faces,
                       const FlameOptions& opt = {});

// beta, psi and theta of one mesh (3V): least squares of [S E] at zero pose, then
// Levenberg-Marquardt on all of them. Throws mg::Error on a wrong length or a non-finite coordinate.
FlameFit fit_flame_mesh(const FlameModel& m, const Eigen::VectorXd& mesh);

// The model as the fit sees it (flame_kinematics.hpp): rest0 = T_bar, joints0 = J_bar, S, JS, E, W
// (pointers into m, which must outlive it).
flame::SkinnedShape flame_shape(const FlameModel& m);

// M(beta, psi, theta), 3V. Throws mg::Error on wrong weight lengths.
Eigen::VectorXd flame_vertices(const FlameModel& m, const Eigen::VectorXd& beta, const Eigen::VectorXd& psi,
                               const FlamePose& theta);
// The identity mesh M(beta, 0, 0): rest pose, neutral expression.
Eigen::VectorXd flame_identity_mesh(const FlameModel& m, const Eigen::VectorXd& beta);
// The expression mesh M(0, psi, theta'): the template with the expression and the jaw pose (FLAME's
// expression parameters); theta' keeps theta's jaw and drops the global rotation, the neck and the
// translation: the head's pose, not its expression.
Eigen::VectorXd flame_expression_mesh(const FlameModel& m, const Eigen::VectorXd& psi, const FlamePose& theta);

}  // namespace mg::baselines
