#pragma once
// The kinematics of the FLAME-style model (Li et al., SIGGRAPH Asia 2017, eq. 1-4; docs/baselines.md,
// "FLAME-style (trained here)"): axis-angle rotations (Rodrigues), the kinematic chain
// root (global) -> neck -> jaw, linear blend skinning (LBS) and the Gauss-Newton Jacobian of the
// skinned vertices, in double.
//
// Conventions. K = 3 joints, k = 0 root, 1 neck, 2 jaw; parent(k) = k - 1. Joint positions J are
// 3 by 3, row k = joint k (mm). theta_k is joint k's rotation relative to its parent, as a matrix
// R_k (exp of the axis-angle vector). The world rotation of joint k is Rw_k = R_0 ... R_k; its world
// position p_0 = J_0 + t, p_k = p_{k-1} + Rw_{k-1} (J_k - J_{k-1}) (t: a global translation). The
// skinning transform of joint k is the affine map A_k(x) = Rw_k (x - J_k) + p_k = Rw_k x + o_k, and
// LBS gives vertex v the blend y_v = sum_k W(v, k) A_k(x_v), W's rows on the simplex.
// Meshes are flat 3V vectors x0 y0 z0 x1 ...; W is V by 3.
#include <Eigen/Core>
#include <array>

namespace mg::baselines::flame {

inline constexpr int kJoints = 3;  // root, neck, jaw
using Rotations = std::array<Eigen::Matrix3d, kJoints>;
using Joints = Eigen::Matrix3d;  // row k = joint k

// R = exp([w]x) (Rodrigues), exact at w = 0.
Eigen::Matrix3d rodrigues(const Eigen::Vector3d& w);
// The axis-angle vector of a rotation matrix, |w| in [0, pi].
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R);

// The world frames of the chain for local rotations R, rest joints J and translation t.
struct Chain {
  Rotations Rw;                            // world rotations Rw_k
  std::array<Eigen::Vector3d, kJoints> p;  // world joint positions p_k
  std::array<Eigen::Vector3d, kJoints> o;  // skinning offsets: A_k(x) = Rw_k x + o_k
};
// o_k is computed as t + sum_{l <= k} (Rw_{l-1} - Rw_l) J_l (Rw_{-1} = I), the same map, so that at
// zero pose every o_k is exactly t and the rest pose reproduces the rest shape bit for bit.
Chain chain(const Rotations& R, const Joints& J, const Eigen::Vector3d& t);

// y = LBS(x, W, chain): y_v = B_v x_v + sum_k W(v, k) o_k, B_v = sum_k W(v, k) Rw_k (the same blend,
// summed so that B_v = I exactly at zero pose when W's rows sum to 1 exactly). x, y: 3V.
Eigen::VectorXd skin(const Eigen::VectorXd& x, const Eigen::MatrixXd& W, const Chain& c);
// The rest-pose x of a posed y (the per-vertex inverse of the blended transform): x_v =
// (sum_k W(v, k) Rw_k)^-1 (y_v - sum_k W(v, k) o_k). FLAME's "unposing" of a registration.
Eigen::VectorXd unskin(const Eigen::VectorXd& y, const Eigen::MatrixXd& W, const Chain& c);

// The Jacobian of y = LBS(rest0 + S beta + E psi, W, chain(R_k exp([d_k]x), joints0 + JS beta, t))
// with respect to (beta, psi, d_0, d_1, d_2, t) at d = 0, 3V by (r_id + r_exp + 12) (r_id = 0:
// beta not fitted). x is the rest shape at the current beta, psi. A right perturbation of R_k turns
// joint k and its descendants about p_k by the world axis Rw_k d_k, so column (d_k, c) of vertex v
// is (Rw_k e_c) x (sum_{m >= k} W(v, m) A_m(x_v) - (sum_{m >= k} W(v, m)) p_k). JS: 9 by r_id,
// d (joint k, coordinate c) / d beta at row 3k + c.
Eigen::MatrixXd skin_jacobian(const Eigen::VectorXd& x, const Eigen::MatrixXd& W, const Chain& c,
                              const Eigen::MatrixXd* S, const Eigen::MatrixXd& JS, const Eigen::MatrixXd* E);

// One skinned shape as a fit sees it: the trained model (rest0 = T_bar, joints0 = J_bar, S and
// JS = J_reg S), or a training identity during training (rest0 = its neutral, joints0 = J_reg of
// it, S = nullptr: beta is not fitted). E may have 0 columns.
struct SkinnedShape {
  const Eigen::VectorXd* rest0 = nullptr;
  Joints joints0 = Joints::Zero();
  const Eigen::MatrixXd* S = nullptr;
  Eigen::MatrixXd JS;  // 9 by r_id (empty without S)
  const Eigen::MatrixXd* E = nullptr;
  const Eigen::MatrixXd* W = nullptr;
};
// What is fitted, and the shape it gives: rest = rest0 + S beta + E psi, joints = joints0 + JS beta.
struct PoseState {
  Eigen::VectorXd beta, psi;  // r_id (0 without S), r_exp
  Rotations R{Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity()};
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};
Eigen::VectorXd rest_shape(const SkinnedShape& s, const PoseState& p);
Chain state_chain(const SkinnedShape& s, const PoseState& p);
Eigen::VectorXd skinned(const SkinnedShape& s, const PoseState& p);  // the posed mesh, 3V

// Levenberg-Marquardt (Marquardt's diagonal scaling) on |skinned(s, p) - target|^2 from p, the
// rotations updated on the manifold (R_k <- R_k exp([d_k]x)). Stops when a step lowers the cost by
// less than 1e-15 of it, the cost is below 1e-30 |target|^2, or after max_iterations. Returns the
// iterations used; *cost = the final squared error.
int levenberg_marquardt(const SkinnedShape& s, const Eigen::VectorXd& target, PoseState& p, int max_iterations,
                        double* cost);

}  // namespace mg::baselines::flame
